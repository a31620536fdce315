"""The co-simulation master: instantiates the four subsystem FMUs of the SSP system through
fmpy's FMU2Slave API, initialises them from the shared steady state, advances them with a fixed
communication step and exchanges the boundary variables of the system's connections.

Algorithms (docs/cosimulation.md):
- "jacobi": every FMU steps with the outputs of the previous communication point;
- "gauss-seidel": drawworks → pdm → bit → string, each once, with the freshest outputs;
- "iterative": the step taken twice, all four FMUs rolled back through their FMU state between
  the passes: the first learns the string's waves at its predicted state (its `_predicted`
  outputs), the second repeats the step with them; in each pass the stiff motor–bit exchange is
  iterated to a fixed point (bit and pdm rolled back between iterations). At the solver step
  this solves the monolithic scheme's own equations.

Every crossing value exists once per Heun stage (fmus.md): the partners' predictor stage solves
against the string's waves at the step's start, their corrector stage against its `_predicted`
waves. With extrapolation "linear" those come from the string's end-of-step waves extrapolated
to the end of the step about to be taken, v(t) + h (v(t) − v(t − h_prev)) / h_prev (U¹ is a
forward-Euler prediction of the state at t + h); with "none" they are the string's own
`_predicted` outputs of the previous step, as a master that only wires outputs to inputs gives.
The motor–bit exchange is never extrapolated (it is stiff: extrapolating it is unstable at 4
solver steps); iterate it instead.
"""

import math
import shutil
import time
from ctypes import byref
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2Real
from fmpy.fmi2 import fmi2FMUstate, fmi2True, fmi2ValueReference, fmi2Warning
from fmpy import calloc, free

from drillsim.cosim import ALGORITHMS, EXTRAPOLATIONS
from drillsim.cosim.system import read_ssd
from drillsim.results import RESULT_COLUMNS, RPM

EXTRAPOLATED_SOURCE = "string"
PREDICTED = "_predicted"
ORDER = ("drawworks", "pdm", "bit", "string")

# results column → (instance, variable, scale to drilling units)
RESULT_SOURCES = {
    "rop_m_per_h": ("bit", "rop", 3600.0),
    "srp_m_per_h": ("drawworks", "surface_velocity", 3600.0),
    "hook_load_kN": ("drawworks", "hook_load", 1e-3),
    "wob_kN": ("bit", "wob", 1e-3),
    "bit_rpm": ("pdm", "bit_speed", RPM),
    "stator_rpm": ("pdm", "stator_speed", RPM),
    "tob_kNm": ("bit", "tob", 1e-3),
    "motor_flow_rel": ("pdm", "motor_flow_rel", 1.0),
    "pdm_dp_MPa": ("pdm", "pdm_pressure_drop", 1e-6),
    "standpipe_pressure_MPa": ("string", "standpipe_pressure", 1e-6),
    "bottomhole_pressure_MPa": ("string", "bottomhole_pressure", 1e-6),
    "surface_torque_kNm": ("string", "surface_torque", 1e-3),
    "bit_depth_m": ("bit", "bit_depth", 1.0),
}


class CosimError(RuntimeError):
    """A co-simulation failure, naming the instance, the FMI function and the time."""


class Instance:
    """One FMU instance: value references by name, typed get/set, and the messages it logged."""

    def __init__(self, name, fmu_path, unzip_dir):
        self.name = name
        self.md = read_model_description(str(fmu_path))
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

    def set_parameter(self, t, name, value):
        if name not in self.vr:
            raise CosimError(f"{self.name}: has no parameter {name!r}")
        kind = self.types[name]
        if kind == "String":
            self.call(t, "setString", [self.vr[name]], [str(value)])
        elif kind == "Boolean":
            self.call(t, "setBoolean", [self.vr[name]], [bool(value)])
        else:
            self.call(t, "setReal", [self.vr[name]], [float(value)])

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


class Coordinator:
    """The four instances of an SSP system, their connections and one communication step."""

    def __init__(self, ssd_path, *, scenario=None, parameters=None, algorithm="gauss-seidel",
                 extrapolation="linear", iterations=4, tolerance=1e-10):
        if algorithm not in ALGORITHMS:
            raise CosimError(f"unknown algorithm {algorithm!r}: choose one of {', '.join(ALGORITHMS)}")
        if extrapolation not in EXTRAPOLATIONS:
            raise CosimError(f"unknown extrapolation {extrapolation!r}: choose one of {', '.join(EXTRAPOLATIONS)}")
        self.algorithm = algorithm
        self.extrapolation = extrapolation
        self._string_before = None  # (values, step) of the string's previous communication point
        self.iterations = iterations
        self.tolerance = tolerance
        ssd_path = Path(ssd_path)
        components, self.connections, bound = read_ssd(ssd_path)
        self.instances = {}
        self._unzipped = []
        try:
            for name, source in components.items():
                fmu = (ssd_path.parent / source) if not Path(source).is_absolute() else Path(source)
                if not fmu.exists():
                    fmu = ssd_path.parent / Path(source).name
                unzip = extract(str(fmu))
                self._unzipped.append(unzip)
                self.instances[name] = Instance(name, fmu, unzip)
            for inst in self.instances.values():
                inst.instantiate()
                inst.call(0.0, "setupExperiment", None, 0.0)
                inst.call(0.0, "enterInitializationMode")
                values = dict(bound.get(inst.name, {}))
                if scenario is not None:
                    values["scenario"] = scenario
                values.update(parameters or {})
                for k, v in values.items():
                    inst.set_parameter(0.0, k, v)
                inst.call(0.0, "exitInitializationMode")
                if inst.refused():
                    raise CosimError(f"{inst.name}: refused at initialisation: {inst.refused()[-1][2]}")
            self.inputs = {name: [] for name in self.instances}
            for a, av, b, bv in self.connections:
                self.inputs[b].append((a, av, bv))
            self.outputs = {name: sorted({av for a, av, b, bv in self.connections if a == name})
                            for name in self.instances}
            for name, (inst, var, _scale) in RESULT_SOURCES.items():
                if var not in self.outputs[inst]:
                    self.outputs[inst].append(var)
            self.outputs = {name: tuple(names) for name, names in self.outputs.items()}
            self._bind()
            for name, inst in self.instances.items():
                inst.get_outputs(0.0)
            # the solver step for these parameters, as every unit computed it (one scenario, so
            # one step: a disagreement means the SSP bound different parameters on them)
            solver_steps = {name: inst.get_values(0.0, ["solver_step"])["solver_step"]
                            for name, inst in self.instances.items()}
            if len(set(solver_steps.values())) != 1:
                raise CosimError("the FMUs disagree on the solver step: " + ", ".join(
                    f"{n} {v!r} s" for n, v in solver_steps.items()))
            self.step_size = solver_steps["string"]
        except BaseException:
            self.free()
            raise

    def _bind(self):
        """The exchange as arrays: every instance's outputs side by side in self.flat, the
        string's extrapolated to the end of the step after them, and per instance the places
        in self.flat its inputs come from (as they are, and with the string's `_predicted`
        waves taken from the extrapolated ones)."""
        start, at = 0, {}
        for name in self.instances:
            at[name] = start
            start += len(self.outputs[name])
        source = self.outputs.get(EXTRAPOLATED_SOURCE, ())
        self._string = (at.get(EXTRAPOLATED_SOURCE, 0), at.get(EXTRAPOLATED_SOURCE, 0) + len(source))
        self._extrapolated = start
        self.flat = np.zeros(start + len(source))
        self._at = {(name, var): at[name] + i for name, names in self.outputs.items() for i, var in enumerate(names)}
        self._gather = {}
        for name, inst in self.instances.items():
            ins = self.inputs[name]
            raw = np.array([self._at[(a, av)] for a, av, _bv in ins], dtype=np.intp)
            ext = raw.copy()
            for k, (a, av, _bv) in enumerate(ins):
                if a == EXTRAPOLATED_SOURCE and av.endswith(PREDICTED) and av[:-len(PREDICTED)] in source:
                    ext[k] = start + source.index(av[:-len(PREDICTED)])
            self._gather[name] = (raw, ext)
            inst.bind([bv for _a, _av, bv in ins], self.outputs[name], self.flat, at[name])
        # the string's outputs a repeated pass starts from: all but its `_predicted` waves
        self._string_restart = np.array([i for i, v in enumerate(source) if not v.endswith(PREDICTED)],
                                        dtype=np.intp)
        self._result = (np.array([self._at[(inst, var)] for inst, var, _s in
                                  (RESULT_SOURCES[c] for c in RESULT_COLUMNS[1:])], dtype=np.intp),
                        np.array([RESULT_SOURCES[c][2] for c in RESULT_COLUMNS[1:]]))

    def value(self, name, var):
        """The latest output `var` of instance `name`."""
        return float(self.flat[self._at[(name, var)]])

    def _extrapolate(self, t, h, start):
        """The string's waves extrapolated to t + h from its last two communication points,
        v(t) + h (v(t) − v(t − h_prev)) / h_prev; False where there is nothing to extrapolate."""
        if self.extrapolation != "linear" or self._string_before is None:
            return False
        before, h_before = self._string_before
        ahead = self.flat[self._extrapolated:]
        np.subtract(start, before, out=ahead)
        ahead *= h / h_before
        ahead += start
        total = sum(ahead.tolist())
        if total - total != 0.0:
            raise CosimError(f"the string's waves extrapolated to t = {t + h:.6g} s are not finite")
        return True

    def _feed(self, t, name, extrapolated):
        """Set the inputs of `name` for the step from t: the string's waves at the step's start
        as they are; its waves at its predicted state (`_predicted`) the extrapolated ones when
        `extrapolated`, else the string's own."""
        inst = self.instances[name]
        raw, ext = self._gather[name]
        self.flat.take(ext if extrapolated else raw, out=inst.inputs)
        inst.set_inputs(t)

    def _advance(self, t, h, name):
        """doStep of `name` from t to t + h, and its outputs read back."""
        inst = self.instances[name]
        inst.call(t, "fmi2DoStep", inst.component, t, h, fmi2True)
        inst.get_outputs(t + h)

    def _step_one(self, t, h, name, extrapolated):
        self._feed(t, name, extrapolated)
        self._advance(t, h, name)

    def _motor_and_bit(self, t, h, extrapolated):
        """The stiff motor–bit exchange iterated to a fixed point of both stages' bit speeds,
        bit and pdm rolled back through their FMU state between iterations. The first bit step
        takes the pdm's latest outputs as its guess (in a second pass, the first pass's)."""
        pdm, bit = self.instances["pdm"], self.instances["bit"]
        saved = (pdm.get_state(t), bit.get_state(t))
        try:
            previous = None
            for k in range(self.iterations):
                if k:
                    pdm.set_state(t, saved[0])
                    bit.set_state(t, saved[1])
                self._step_one(t, h, "bit", extrapolated)
                self._step_one(t, h, "pdm", extrapolated)
                speeds = (self.value("pdm", "bit_speed"), self.value("pdm", "bit_speed_predictor"))
                if previous is not None and all(abs(a - b) <= self.tolerance * (abs(a) + 1.0)
                                                for a, b in zip(speeds, previous)):
                    break
                previous = speeds
            else:  # not converged: the bit's final step takes the last speeds
                bit.set_state(t, saved[1])
                self._step_one(t, h, "bit", extrapolated)
        finally:
            pdm.free_state(t, saved[0])
            bit.free_state(t, saved[1])

    def step(self, t, h):
        """One communication step from t to t + h."""
        s0, s1 = self._string
        start = self.flat[s0:s1].copy()
        extrapolated = self._extrapolate(t, h, start)
        if self.algorithm == "jacobi":
            for name in ORDER:
                self._feed(t, name, extrapolated)
            for name in ORDER:
                self._advance(t, h, name)
        elif self.algorithm == "gauss-seidel":
            for name in ("drawworks", "pdm", "bit", "string"):
                self._step_one(t, h, name, extrapolated)
        else:
            # pass 1 learns the string's predicted waves; pass 2 repeats the step with them
            saved = {n: inst.get_state(t) for n, inst in self.instances.items()}
            try:
                for again in (False, True):
                    if again:
                        for n, inst in self.instances.items():
                            inst.set_state(t, saved[n])
                        restart = self._string_restart
                        self.flat[s0:s1][restart] = start[restart]
                    self._step_one(t, h, "drawworks", extrapolated and not again)
                    self._motor_and_bit(t, h, extrapolated and not again)
                    self._step_one(t, h, "string", extrapolated and not again)
            finally:
                for n, inst in self.instances.items():
                    inst.free_state(t, saved[n])
        self._string_before = (start, h)

    def row(self, t):
        """A results row (RESULT_COLUMNS, drilling units) from the current outputs."""
        where, scale = self._result
        return [t] + (self.flat[where] * scale).tolist()

    def free(self):
        for inst in getattr(self, "instances", {}).values():
            inst.free()
        for d in getattr(self, "_unzipped", []):
            shutil.rmtree(d, ignore_errors=True)
        self._unzipped = []


def cosimulate(ssd_path, *, scenario, t_end, step=None, algorithm="gauss-seidel", extrapolation="linear",
               parameters=None, output_interval=0.01, on_rows=None, progress=None):
    """Run the system of ssd_path on a scenario to t_end with communication step `step`
    (default: the solver's step). Rows go to on_rows as they are made. Returns a summary."""
    t0 = time.perf_counter()
    coord = Coordinator(ssd_path, scenario=scenario, parameters=parameters, algorithm=algorithm,
                        extrapolation=extrapolation)
    try:
        h = coord.step_size if step is None else float(step)
        n = int(round(t_end / h))
        every = max(1, int(round(output_interval / h)))
        if on_rows is not None:
            on_rows(np.array([coord.row(0.0)]))
        chunk = []
        t_start = time.perf_counter()
        for k in range(n):
            t = k * h
            coord.step(t, h)
            if (k + 1) % every == 0:
                chunk.append(coord.row((k + 1) * h))
                if len(chunk) >= 50 and on_rows is not None:
                    on_rows(np.array(chunk))
                    chunk = []
                if progress is not None:
                    progress((k + 1) * h)
        if chunk and on_rows is not None:
            on_rows(np.array(chunk))
        wall = time.perf_counter() - t0
        return {"scenario": scenario, "algorithm": algorithm, "extrapolation": extrapolation, "step_s": h, "steps": n,
                "wall_time_s": wall, "wall_time_stepping_s": time.perf_counter() - t_start,
                "t_end_s": n * h}
    finally:
        coord.free()

