"""One FMU instance behind fmpy's FMU2Slave: value references by name, typed get/set (Real,
Integer, Boolean, String) from the modelDescription, the stepping loop's FMI functions called
raw, FMU states, and the messages the instance logged. Every failed call raises CosimError
naming the instance, the FMI function, the status and the time."""

import math
from ctypes import byref

import numpy as np
from fmpy import calloc, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2Real
from fmpy.fmi2 import fmi2FMUstate, fmi2ValueReference, fmi2Warning

# FMI 2.0 types and the setter fmpy offers for each (an Enumeration is set as an Integer)
SETTERS = {"Real": ("setReal", float), "Integer": ("setInteger", int), "Enumeration": ("setInteger", int),
           "Boolean": ("setBoolean", bool), "String": ("setString", str)}
GETTERS = {"Real": "getReal", "Integer": "getInteger", "Enumeration": "getInteger", "Boolean": "getBoolean",
           "String": "getString"}


class CosimError(RuntimeError):
    """A co-simulation failure, naming the instance, the FMI function and the time."""


class Instance:
    """One FMU instance: value references by name, typed get/set, and the messages it logged."""

    def __init__(self, name, fmu_path, unzip_dir, model_description=None):
        self.name = name
        self.md = model_description or read_model_description(str(fmu_path))
        if self.md.coSimulation is None:
            raise CosimError(f"{name}: {fmu_path} is not a co-simulation FMU")
        self.model_identifier = self.md.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages = []
        self._buffers = {}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.instantiated = False
        self._raw = {}

    def _log(self, env, instance, status, category, message):
        self.messages.append((status, (category or b"").decode(errors="replace"),
                              (message or b"").decode(errors="replace")))

    # the stepping loop's FMI functions, called as fmpy loaded them (argument and result types
    # set) but without its Python wrapper around each call: the status is tested here
    STEPPING = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep", "fmi2GetFMUstate", "fmi2SetFMUstate",
                "fmi2FreeFMUstate")

    def call(self, t, function, *args):
        raw = self._raw.get(function)
        if raw is not None:
            status = raw(*args)
            if status > fmi2Warning:
                self._failed(t, function, status)
            return status
        try:
            return getattr(self.fmu, function)(*args)
        except FMICallException as err:
            self._failed(t, function, err.status)

    # the rollbacks of the iterative algorithm, through the raw functions as the stepping is
    def get_state(self, t):
        """fmi2GetFMUstate: a new FMU state of this instance."""
        state = fmi2FMUstate()
        self.call(t, "fmi2GetFMUstate", self.component, byref(state))
        return state

    def set_state(self, t, state):
        """fmi2SetFMUstate."""
        self.call(t, "fmi2SetFMUstate", self.component, state)

    def free_state(self, t, state):
        """fmi2FreeFMUstate."""
        self.call(t, "fmi2FreeFMUstate", self.component, byref(state))

    def _failed(self, t, function, status):
        said = "; ".join(m[2] for m in self.messages[-3:])
        raise CosimError(f"{self.name}: {function} failed with status {status} at t = {t:.6g} s"
                         + (f": {said}" if said else "")) from None

    def instantiate(self):
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as err:
            raise CosimError(f"{self.name}: fmi2Instantiate failed: {err}") from None
        self.instantiated = True
        self.component = self.fmu.component
        self._raw = {name: getattr(self.fmu.dll, name) for name in self.STEPPING}

    def _buffer(self, names):
        """(value references, values, count) as ctypes arrays for this tuple of Real variables,
        made once: fmpy's setReal/getReal build both arrays on every call, and the stepping
        loop sets and gets the same variables every step."""
        entry = self._buffers.get(names)
        if entry is None:
            for k in names:
                if k not in self.types:
                    raise CosimError(f"{self.name}: has no variable {k!r}")
                if self.types[k] != "Real":
                    raise CosimError(f"{self.name}: {k!r} is a {self.types[k]} variable, not a Real one")
            n = len(names)
            entry = ((fmi2ValueReference * n)(*[self.vr[k] for k in names]), (fmi2Real * n)(), n)
            self._buffers[names] = entry
        return entry

    def _refuse_nonfinite(self, t, what, names, values):
        for k, v in zip(names, values):
            if not math.isfinite(v):
                raise CosimError(f"{self.name}: {what} {k} = {v!r} is not finite at t = {t:.6g} s")

    def outputs_of_type(self, *types):
        """Names of this instance's outputs of the given FMI types, in modelDescription order."""
        return tuple(v.name for v in self.md.modelVariables if v.causality == "output" and v.type in types)

    def set_parameter(self, t, name, value):
        """Set a variable (a parameter before initialisation ends, or an input) by name, converted
        to its declared FMI type; a value that type cannot hold is refused naming it."""
        if name not in self.vr:
            raise CosimError(f"{self.name}: has no parameter {name!r}")
        kind = self.types[name]
        setter, convert = SETTERS[kind]
        if kind in ("Integer", "Enumeration") and not (isinstance(value, (int, np.integer))
                                                       or (isinstance(value, float) and value.is_integer())):
            raise CosimError(f"{self.name}: {name} = {value!r}: an {kind} variable takes a whole number")
        if kind == "Real" and isinstance(value, (str, bool)):
            raise CosimError(f"{self.name}: {name} = {value!r}: a Real variable takes a number")
        self.call(t, setter, [self.vr[name]], [convert(value)])

    def get_typed(self, t, names):
        """{name: value} of variables of any FMI type, one get call per type."""
        by_type = {}
        for k in names:
            if k not in self.types:
                raise CosimError(f"{self.name}: has no variable {k!r}")
            by_type.setdefault(GETTERS[self.types[k]], []).append(k)
        got = {}
        for getter, group in by_type.items():
            got.update(zip(group, self.call(t, getter, [self.vr[k] for k in group])))
        return {k: got[k] for k in names}

    def set_typed(self, t, values):
        """Set inputs of any FMI type, one set call per type."""
        by_type = {}
        for k, v in values.items():
            by_type.setdefault(SETTERS[self.types[k]], []).append((self.vr[k], v))
        for (setter, convert), pairs in by_type.items():
            self.call(t, setter, [vr for vr, _v in pairs], [convert(v) for _vr, v in pairs])

    def get_values(self, t, names):
        """{name: value} of Real variables through fmi2GetReal; a non-finite output is refused."""
        names = tuple(names)
        vr, buf, n = self._buffer(names)
        self.call(t, "fmi2GetReal", self.fmu.component, vr, n, buf)
        got = buf[:]
        total = sum(got)
        if total - total != 0.0:
            self._refuse_nonfinite(t, "output", names, got)
        return dict(zip(names, got))

    def bind(self, inputs, outputs, flat, start):
        """The stepping loop's exchange: `inputs` (names) set from self.inputs, an array the
        coordinator fills, and `outputs` (names) read by fmi2GetReal straight into
        flat[start:start + len(outputs)]."""
        self._set_names = tuple(inputs)
        self._set_vr, buf, self._set_n = self._buffer(self._set_names)
        self.inputs = np.frombuffer(buf, dtype=np.float64)
        self._set_buf = buf
        self._get_names = tuple(outputs)
        self._get_vr, _unused, self._get_n = self._buffer(self._get_names)
        self.outputs = flat[start:start + self._get_n]
        self._get_buf = (fmi2Real * self._get_n).from_buffer(flat, start * flat.itemsize)

    def set_inputs(self, t):
        """fmi2SetReal of the bound inputs as they stand in self.inputs."""
        if self._set_n:
            self.call(t, "fmi2SetReal", self.component, self._set_vr, self._set_n, self._set_buf)

    def get_outputs(self, t):
        """fmi2GetReal of the bound outputs into their place; a non-finite output is refused."""
        self.call(t, "fmi2GetReal", self.component, self._get_vr, self._get_n, self._get_buf)
        got = self.outputs.tolist()
        total = sum(got)
        if total - total != 0.0:
            self._refuse_nonfinite(t, "output", self._get_names, got)

    def refused(self):
        """Messages the FMU logged with fmi2Error status or worse."""
        return [m for m in self.messages if m[0] >= 3]

    def free(self):
        if self.instantiated:
            try:
                self.fmu.terminate()
            except Exception:
                pass
            try:
                self.fmu.freeInstance()
            except Exception:
                pass
            self.instantiated = False
