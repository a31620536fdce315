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
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2Real
from fmpy.fmi2 import fmi2ValueReference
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

    def _log(self, env, instance, status, category, message):
        self.messages.append((status, (category or b"").decode(errors="replace"),
                              (message or b"").decode(errors="replace")))

    def call(self, t, function, *args):
        try:
            return getattr(self.fmu, function)(*args)
        except FMICallException as err:
            said = "; ".join(m[2] for m in self.messages[-3:])
            raise CosimError(f"{self.name}: {function} failed with status {err.status} at t = {t:.6g} s"
                             + (f": {said}" if said else "")) from None

    def instantiate(self):
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as err:
            raise CosimError(f"{self.name}: fmi2Instantiate failed: {err}") from None
        self.instantiated = True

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

    def set_values(self, t, values):
        """Set Real variables {name: value} through fmi2SetReal; a non-finite value is refused
        before anything is set."""
        self.set_list(t, tuple(values), list(values.values()))

    def set_list(self, t, names, floats):
        """set_values for a tuple of names and a list of their values (the stepping loop's form)."""
        floats = [float(v) for v in floats]
        total = sum(floats)
        if total - total != 0.0:  # inf or nan somewhere (or an overflowing sum): find it
            self._refuse_nonfinite(t, "input", names, floats)
        if not names:
            return
        vr, buf, n = self._buffer(names)
        buf[:] = floats
        self.call(t, "fmi2SetReal", self.fmu.component, vr, n, buf)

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
            # per instance: its input names, where each comes from, and which of them are the
            # string's `_predicted` waves with the end-of-step wave each extrapolates ("linear")
            self._feeds = {name: (tuple(bv for _a, _av, bv in ins), [(a, av) for a, av, _bv in ins],
                                  [(k, av[:-len(PREDICTED)]) for k, (a, av, _bv) in enumerate(ins)
                                   if a == EXTRAPOLATED_SOURCE and av.endswith(PREDICTED)])
                           for name, ins in self.inputs.items()}
            self.outputs = {name: sorted({av for a, av, b, bv in self.connections if a == name})
                            for name in self.instances}
            for name, (inst, var, _scale) in RESULT_SOURCES.items():
                if var not in self.outputs[inst]:
                    self.outputs[inst].append(var)
            self.outputs = {name: tuple(names) for name, names in self.outputs.items()}
            self.values = {name: inst.get_values(0.0, self.outputs[name]) for name, inst in self.instances.items()}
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

    def _feed(self, t, name, h, fresh=False):
        """Set the inputs of `name` for the step from t to t + h. The string's waves at the
        step's start go in as they are; its waves at its predicted state (`_predicted`) are
        the string's own values when `fresh` (a repeated pass) or with extrapolation "none",
        else its end-of-step waves extrapolated to t + h."""
        names, sources, predicted = self._feeds[name]
        values = self.values
        floats = [values[a][av] for a, av in sources]
        if not fresh and self.extrapolation == "linear" and self._string_before is not None:
            before, h_before = self._string_before
            now = values[EXTRAPOLATED_SOURCE]
            for k, base in predicted:
                floats[k] = now[base] + (now[base] - before[base]) * (h / h_before)
        self.instances[name].set_list(t, names, floats)

    def _advance(self, t, h, name):
        """doStep of `name` from t to t + h, and its outputs read back."""
        self.instances[name].call(t, "doStep", t, h)
        self.values[name] = self.instances[name].get_values(t + h, self.outputs[name])

    def _step_one(self, t, h, name, fresh=False):
        self._feed(t, name, h, fresh)
        self._advance(t, h, name)

    def _motor_and_bit(self, t, h, fresh):
        """The stiff motor–bit exchange iterated to a fixed point of both stages' bit speeds,
        bit and pdm rolled back through their FMU state between iterations. The first bit step
        takes the pdm's latest outputs as its guess (in a second pass, the first pass's)."""
        pdm, bit = self.instances["pdm"], self.instances["bit"]
        saved = (pdm.call(t, "getFMUstate"), bit.call(t, "getFMUstate"))
        try:
            previous = None
            for k in range(self.iterations):
                if k:
                    pdm.call(t, "setFMUstate", saved[0])
                    bit.call(t, "setFMUstate", saved[1])
                self._step_one(t, h, "bit", fresh)
                self._step_one(t, h, "pdm", fresh)
                speeds = (self.values["pdm"]["bit_speed"], self.values["pdm"]["bit_speed_predictor"])
                if previous is not None and all(abs(a - b) <= self.tolerance * (abs(a) + 1.0)
                                                for a, b in zip(speeds, previous)):
                    break
                previous = speeds
            else:  # not converged: the bit's final step takes the last speeds
                bit.call(t, "setFMUstate", saved[1])
                self._step_one(t, h, "bit", fresh)
        finally:
            pdm.call(t, "freeFMUstate", saved[0])
            bit.call(t, "freeFMUstate", saved[1])

    def step(self, t, h):
        """One communication step from t to t + h."""
        start = self.values[EXTRAPOLATED_SOURCE]
        if self.algorithm == "jacobi":
            for name in ORDER:
                self._feed(t, name, h)
            for name in ORDER:
                self._advance(t, h, name)
        elif self.algorithm == "gauss-seidel":
            for name in ("drawworks", "pdm", "bit", "string"):
                self._step_one(t, h, name)
        else:
            # pass 1 learns the string's predicted waves; pass 2 repeats the step with them
            saved = {n: inst.call(t, "getFMUstate") for n, inst in self.instances.items()}
            try:
                for fresh in (False, True):
                    if fresh:
                        for n, inst in self.instances.items():
                            inst.call(t, "setFMUstate", saved[n])
                        self.values[EXTRAPOLATED_SOURCE] = {**start, **{
                            k: v for k, v in self.values[EXTRAPOLATED_SOURCE].items() if k.endswith(PREDICTED)}}
                    self._step_one(t, h, "drawworks", fresh)
                    self._motor_and_bit(t, h, fresh)
                    self._step_one(t, h, "string", fresh)
            finally:
                for n, inst in self.instances.items():
                    inst.call(t, "freeFMUstate", saved[n])
        self._string_before = (start, h)

    def row(self, t):
        """A results row (RESULT_COLUMNS, drilling units) from the current outputs."""
        return [t] + [self.values[inst][var] * scale for inst, var, scale in
                      (RESULT_SOURCES[c] for c in RESULT_COLUMNS[1:])]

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

