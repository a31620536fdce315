"""FMU fuzzing through fmpy: random sequences of set / get / doStep with NaN, ±inf, huge and
negative values, zero / negative / fractional step sizes and calls out of order, for each of
the five FMUs, each in its own subprocess (the importing process must survive).

The driver is this file run as a script:

    python tests/test_fmu_fuzz.py FMU_PATH --seed 1 --sequences 40     # prints FUZZ-SUMMARY {json}

Expected behaviour (docs/fmus.md): a refused value is logged with fmi2Error status naming the
variable and the call returns fmi2OK (pythonfmu turns a Python exception into fmi2Fatal, so the
slaves never raise) or fmi2Error / fmi2Discard; every doStep then returns fmi2Discard until the
variable gets a valid value; a bad step size is discarded the same way, and so is a step whose
outputs would not be finite (the state stays that before the step): every value read is finite.
An unknown or wrong-type value reference is logged naming it. Never fmi2Fatal (4).
Counts and findings: docs/robustness.md.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FMU_NAMES = ("StringHydraulics", "Pdm", "Bit", "Drawworks", "DrillingSystem")
# sequences of 10 calls per FMU: the two with the string's PDE solver are fewer (a step costs ~10²
# times the others'); Pdm was 60 while a step on absurd inputs cost ~1 s (P1, fixed)
SEQUENCES = {"StringHydraulics": 200, "Pdm": 300, "Bit": 300, "Drawworks": 300, "DrillingSystem": 200}
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
REFUSED = (DISCARD, ERROR)


# ============================================================================ the driver

class Fuzzer:
    def __init__(self, path, seed, sequences, length=10):
        import numpy as np
        import fmpy
        from fmpy import calloc, free, read_model_description
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self.np = np
        self.rng = np.random.default_rng(seed)
        self.path = str(path)
        self.md = read_model_description(self.path)
        self.name = self.md.coSimulation.modelIdentifier
        self.unzip = fmpy.extract(self.path)
        self.sequences, self.length = sequences, length
        mv = self.md.modelVariables
        self.inputs = [v for v in mv if v.type == "Real" and v.causality == "input"]
        self.params = [v for v in mv if v.type == "Real" and v.causality == "parameter"]
        self.outputs = [v for v in mv if v.type == "Real" and v.causality == "output"]
        self.by_name = {v.name: v for v in mv}
        self.dt = float(self.md.defaultExperiment.stepSize)
        self.counts = Counter()
        self.violations = []
        self.log = []

        def logger(_component, _instance, status, _category, message):
            self.log.append((int(status), (message or b"").decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks, self._logger = cb, logger

    # -- plumbing
    def new(self, initialise=True):
        from fmpy.fmi2 import FMU2Slave
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip, modelIdentifier=self.name,
                        instanceName=f"fuzz{self.counts['instances']}")
        fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.counts["instances"] += 1
        if initialise:
            self.must_ok(fmu.setupExperiment, None, 0.0)
            self.must_ok(fmu.enterInitializationMode)
            self.must_ok(fmu.exitInitializationMode)
        return fmu

    def call(self, fn, *args):
        """(status, result, new log entries) of one FMI call; records any fmi2Fatal."""
        from fmpy.fmi1 import FMICallException
        n = len(self.log)
        try:
            res, status = fn(*args), OK
        except FMICallException as err:
            res, status = None, err.status
        logs = self.log[n:]
        self.counts["calls"] += 1
        if status == FATAL or any(s == FATAL for s, _ in logs):
            self.violate(f"fmi2Fatal from {fn.__name__}{args!r}: {logs}")
        return status, res, logs

    def must_ok(self, fn, *args):
        status, res, logs = self.call(fn, *args)
        if status != OK:
            self.violate(f"{fn.__name__}{args!r} returned {status}, expected fmi2OK: {logs}")
        return res

    def violate(self, what):
        self.counts["violations"] += 1
        if len(self.violations) < 20:
            self.violations.append(what[:600])

    def bounds(self, v):
        lo = float(v.min) if v.min is not None else -math.inf
        hi = float(v.max) if v.max is not None else math.inf
        return lo, hi

    def bad_value(self, v):
        lo, hi = self.bounds(v)
        choices = [math.nan, math.inf, -math.inf]
        if lo > -math.inf:
            choices += [lo - 1.0, lo - 1e300, -1e-300 if lo == 0.0 else lo - abs(lo) * 1e-3]
        if hi < math.inf:
            choices += [hi + 1.0, hi + 1e300]
        return choices[self.rng.integers(len(choices))]

    def extreme_value(self, v):
        """A finite value within the declared bounds, far from any physical one."""
        lo, hi = self.bounds(v)
        choices = [x for x in (1e300, -1e300, 1e12, -1e12, -1.0, 0.0, 5e-324) if lo <= x <= hi]
        return choices[self.rng.integers(len(choices))] if choices else None

    def refused_with_log(self, status, logs, var, value=None):
        """A refused set: fmi2OK with an fmi2Error log naming the variable (or, counted apart as
        `refusal_log_without_variable`, only the value), or fmi2Error / fmi2Discard."""
        errors = [m for s, m in logs if s == ERROR]
        if any(var in m for m in errors):
            return status in (OK,) + REFUSED
        if value is not None and any(str(value) in m for m in errors):
            self.counts["refusal_log_without_variable"] += 1
            return status in (OK,) + REFUSED
        return status in REFUSED

    # -- phase A: inputs, gets and steps on an initialised instance, reused across sequences
    def phase_inputs(self, sequences, follow_schedules):
        fmu = self.new(initialise=False)
        fv = self.by_name["follow_scenario_schedules"]
        self.must_ok(fmu.setBoolean, [fv.valueReference], [follow_schedules])  # False: the inputs drive
        self.must_ok(fmu.setupExperiment, None, 0.0)
        self.must_ok(fmu.enterInitializationMode)
        self.must_ok(fmu.exitInitializationMode)
        refs_in = [v.valueReference for v in self.inputs]
        refs_out = [v.valueReference for v in self.outputs]
        start_in = self.must_ok(fmu.getReal, refs_in) if refs_in else []
        start_out = self.must_ok(fmu.getReal, refs_out)
        if not all(math.isfinite(x) for x in start_in + start_out):
            self.violate("non-finite start values")
        state0 = self.must_ok(fmu.getFMUstate)
        ops = ("set_bad", "set_bad", "set_extreme", "set_normal", "fix", "step", "step", "step", "step_bad",
               "step_huge", "get", "step_time")
        for _seq in range(sequences):
            self.must_ok(fmu.setFMUstate, state0)
            if refs_in:
                self.must_ok(fmu.setReal, refs_in, start_in)
            pending, dirty, t = set(), False, 0.0
            for _ in range(self.length):
                op = ops[self.rng.integers(len(ops))]
                if op.startswith("set") and not self.inputs:
                    op = "get"
                if op == "fix":   # a valid value for one refused variable clears its refusal
                    if not pending:
                        continue
                    name = sorted(pending)[int(self.rng.integers(len(pending)))]
                    i = next(j for j, v in enumerate(self.inputs) if v.name == name)
                    self.must_ok(fmu.setReal, [self.inputs[i].valueReference], [start_in[i]])
                    self.counts["set_valid_clears_refusal"] += 1
                    pending.discard(name)
                elif op.startswith("set"):
                    i = int(self.rng.integers(len(self.inputs)))
                    v = self.inputs[i]
                    if op == "set_bad":
                        x = self.bad_value(v)
                    elif op == "set_extreme":
                        x = self.extreme_value(v)
                        if x is None:
                            continue
                    else:
                        lo, hi = self.bounds(v)
                        x = start_in[i] * (1.0 + 0.05 * self.rng.standard_normal()) + 1e-3 * self.rng.standard_normal()
                        x = min(max(x, lo), hi)
                    status, _, logs = self.call(fmu.setReal, [v.valueReference], [x])
                    if op == "set_bad":
                        self.counts["set_bad_value"] += 1
                        if self.refused_with_log(status, logs, v.name):
                            self.counts["set_bad_value_refused"] += 1
                            pending.add(v.name)
                        else:
                            self.violate(f"{v.name} = {x!r} not refused: status {status}, logs {logs}")
                    else:
                        self.counts["set_valid_" + op[4:]] += 1
                        if status != OK or any(s >= ERROR for s, _ in logs):
                            self.violate(f"{v.name} = {x!r} (in bounds) refused: {status} {logs}")
                        pending.discard(v.name)
                        dirty |= op == "set_extreme"
                elif op in ("step", "step_time"):
                    k = int(self.rng.integers(1, 4))
                    t_call = t if op == "step" else [math.nan, -1.0, 1e300, -t][self.rng.integers(4)]
                    status, _, logs = self.call(fmu.doStep, t_call, k * self.dt)
                    key = "step_valid" if op == "step" else "step_odd_time"
                    self.counts[key] += 1
                    if pending:
                        if status in REFUSED and any(s == ERROR for s, _ in logs):
                            self.counts[key + "_discarded_pending_refusal"] += 1
                        else:
                            self.violate(f"doStep with refused {sorted(pending)} gave {status}, logs {logs}")
                    elif status == OK:
                        self.counts[key + "_ok"] += 1
                        t += k * self.dt
                        self.check_outputs_finite(fmu, refs_out, f"doStep(t={t_call}, {k}*dt)")
                    elif status in REFUSED and (dirty or op == "step_time"):
                        self.counts[key + "_discarded_solver"] += 1   # e.g. a diverged solver on 1e300 inputs
                        dirty = True
                    else:
                        self.violate(f"clean doStep(t={t_call}, {k}*dt) gave {status}: {logs}")
                elif op == "step_huge":   # a whole multiple of the solver step, absurdly long
                    h = [1e20, 1e300][self.rng.integers(2)]
                    status, _, logs = self.call(fmu.doStep, t, h)
                    self.counts["step_huge"] += 1
                    if status == OK:
                        self.counts["step_huge_ok"] += 1
                        self.check_outputs_finite(fmu, refs_out, f"doStep(h={h!r})")
                    elif status in REFUSED:
                        self.counts["step_huge_refused"] += 1
                    else:
                        self.violate(f"doStep(h={h!r}) gave {status}")
                    dirty = True
                elif op == "step_bad":   # sizes that are no step, and odd ones: any positive step is taken
                    h = [0.0, -0.0, -self.dt, math.nan, math.inf, -math.inf, 0.5 * self.dt, 1.5 * self.dt,
                         self.dt * (1 + 1e-3), 1e-300][self.rng.integers(10)]
                    status, _, logs = self.call(fmu.doStep, t, h)
                    if not (h > 0.0 and math.isfinite(h)):
                        self.counts["step_bad_size"] += 1
                        if status in REFUSED:
                            self.counts["step_bad_size_refused"] += 1
                        else:
                            self.violate(f"doStep(h={h!r}) gave {status}")
                    else:
                        self.counts["step_odd_size"] += 1
                        if pending:
                            if not (status in REFUSED and any(s == ERROR for s, _ in logs)):
                                self.violate(f"doStep(h={h!r}) with refused {sorted(pending)} gave {status}")
                        elif status == OK:
                            self.counts["step_odd_size_ok"] += 1
                            t += h
                            self.check_outputs_finite(fmu, refs_out, f"doStep(t={t}, h={h!r})")
                        elif not (status in REFUSED and dirty):
                            self.violate(f"clean doStep(h={h!r}) gave {status}: {logs}")
                else:  # get
                    pool = self.outputs + self.inputs + self.params
                    sel = [pool[j].valueReference for j in self.rng.choice(len(pool), size=min(4, len(pool)),
                                                                            replace=False)]
                    status, vals, logs = self.call(fmu.getReal, sel)
                    self.counts["get"] += 1
                    if status != OK:
                        self.violate(f"getReal gave {status}: {logs}")
                    elif not all(math.isfinite(x) for x in vals):   # a step never leaves NaN (F5)
                        self.violate(f"non-finite values {vals} ({'dirty' if dirty else 'clean'} instance)")
            # recovery: the start state and valid inputs give a normal step again
            self.must_ok(fmu.setFMUstate, state0)
            if refs_in:
                self.must_ok(fmu.setReal, refs_in, start_in)
            status, _, logs = self.call(fmu.doStep, 0.0, self.dt)
            self.counts["sequences"] += 1
            if status == OK:
                self.counts["recovered"] += 1
            else:
                self.violate(f"no recovery after restoring state and inputs: {status} {logs}")
        self.must_ok(fmu.freeFMUstate, state0)
        self.after_terminate(fmu)

    def check_outputs_finite(self, fmu, refs_out, what):
        """An accepted step leaves finite outputs; one that cannot is discarded (F5)."""
        _, vals, _ = self.call(fmu.getReal, refs_out)
        if vals is not None and not all(math.isfinite(x) for x in vals):
            self.counts["step_ok_with_nonfinite_outputs"] += 1
            bad = [v.name for v, x in zip(self.outputs, vals) if not math.isfinite(x)]
            self.violate(f"{what} accepted with non-finite outputs {bad}")

    def after_terminate(self, fmu):
        """getReal / setReal / doStep / terminate after terminate: refused or harmless, never fatal."""
        self.must_ok(fmu.terminate)
        ref = self.outputs[0].valueReference
        status, vals, logs = self.call(fmu.getReal, [ref])
        self.counts["get_after_terminate"] += 1
        if status not in (OK,) + REFUSED:
            self.violate(f"getReal after terminate gave {status}")
        if self.inputs:
            v = self.inputs[0]
            status, _, logs = self.call(fmu.setReal, [v.valueReference], [0.0])
            self.counts["set_after_terminate"] += 1
            if not self.refused_with_log(status, logs, v.name):
                self.violate(f"setReal after terminate not refused: {status} {logs}")
        status, _, logs = self.call(fmu.doStep, 0.0, self.dt)
        self.counts["step_after_terminate"] += 1
        if status not in REFUSED:
            self.violate(f"doStep after terminate gave {status}")
        status, _, _ = self.call(fmu.terminate)
        self.counts["terminate_twice"] += 1
        fmu.freeInstance()

    # -- phase B: parameters after initialisation are refused
    def phase_parameters_after_init(self, n=6):
        fmu = self.new()
        for _ in range(n):
            v = self.params[int(self.rng.integers(len(self.params)))]
            (x,) = self.must_ok(fmu.getReal, [v.valueReference])
            x = [x, x * 1.01, self.bad_value(v)][self.rng.integers(3)]
            status, _, logs = self.call(fmu.setReal, [v.valueReference], [x])
            self.counts["set_parameter_after_init"] += 1
            if self.refused_with_log(status, logs, v.name):
                self.counts["set_parameter_after_init_refused"] += 1
            else:
                self.violate(f"parameter {v.name} = {x!r} after initialisation not refused: {status} {logs}")
        sv = self.by_name["scenario"]
        status, _, logs = self.call(fmu.setString, [sv.valueReference], ["fig9"])
        self.counts["set_parameter_after_init"] += 1
        if self.refused_with_log(status, logs, "scenario"):
            self.counts["set_parameter_after_init_refused"] += 1
        else:
            self.violate(f"scenario after initialisation not refused: {status} {logs}")
        # a refused parameter after initialisation changed nothing: the instance steps on
        status, _, logs = self.call(fmu.doStep, 0.0, self.dt)
        self.counts["step_after_parameter_refusal"] += 1
        if status != 0:
            self.violate(f"doStep after refused (unchanged) parameters gave {status}: {logs}")
        self.after_terminate(fmu)

    # -- phase C: bad parameter values and scenario names before initialisation
    def phase_parameters_before_init(self, n=8):
        fmu = self.new(initialise=False)
        refused = {}
        for _ in range(n):
            v = self.params[int(self.rng.integers(len(self.params)))]
            (x0,) = self.must_ok(fmu.getReal, [v.valueReference])
            x = self.bad_value(v)
            status, _, logs = self.call(fmu.setReal, [v.valueReference], [x])
            self.counts["set_parameter_bad_before_init"] += 1
            if self.refused_with_log(status, logs, v.name):
                self.counts["set_parameter_bad_before_init_refused"] += 1
                refused[v.valueReference] = x0
            else:
                self.violate(f"parameter {v.name} = {x!r} not refused: {status} {logs}")
        sv = self.by_name["scenario"]
        for text in ["", "no-such-scenario", "/nonexistent/dir/x.toml", str(self.unzip), "paper.toml", "../" * 30 + "etc"]:
            status, _, logs = self.call(fmu.setString, [sv.valueReference], [text])
            self.counts["set_scenario_bad"] += 1
            if self.refused_with_log(status, logs, "scenario", text):
                self.counts["set_scenario_bad_refused"] += 1
            else:
                self.violate(f"scenario = {text!r} not refused: {status} {logs}")
        self.must_ok(fmu.setupExperiment, None, 0.0)
        self.must_ok(fmu.enterInitializationMode)
        self.must_ok(fmu.exitInitializationMode)
        status, _, logs = self.call(fmu.doStep, 0.0, self.dt)
        self.counts["step_with_refused_parameters"] += 1
        if status not in REFUSED:
            self.violate(f"doStep with refused parameters gave {status}")
        # give the refused ones valid values again: all of them — but a parameter can no longer
        # be set once initialised, so this instance is done; a fresh one must start cleanly.
        self.after_terminate(fmu)
        fmu = self.new()
        self.must_ok(fmu.doStep, 0.0, self.dt)
        self.counts["fresh_after_refusals_ok"] += 1
        self.must_ok(fmu.terminate)
        fmu.freeInstance()

    # -- phase D: calls out of order
    def phase_out_of_order(self):
        fmu = self.new(initialise=False)
        status, _, logs = self.call(fmu.doStep, 0.0, self.dt)
        self.counts["step_before_setup"] += 1
        if status not in REFUSED:
            self.violate(f"doStep before setupExperiment gave {status}")
        status, vals, _ = self.call(fmu.getReal, [v.valueReference for v in self.outputs])
        self.counts["get_before_init"] += 1
        if status != OK or not all(math.isfinite(x) for x in vals):
            self.violate(f"getReal before initialisation gave {status} {vals}")
        self.must_ok(fmu.setupExperiment, None, 0.0)
        self.must_ok(fmu.enterInitializationMode)
        status, _, _ = self.call(fmu.doStep, 0.0, self.dt)
        self.counts["step_in_init_mode"] += 1
        if status not in REFUSED:
            self.violate(f"doStep in initialisation mode gave {status}")
        self.must_ok(fmu.exitInitializationMode)
        status, _, _ = self.call(fmu.exitInitializationMode)   # twice: harmless
        self.counts["exit_init_twice"] += 1
        self.must_ok(fmu.doStep, 0.0, self.dt)
        status, _, _ = self.call(fmu.doStep, -5.0, self.dt)       # time going backwards
        self.counts["step_time_backwards"] += 1
        if status not in (OK,) + REFUSED:
            self.violate(f"doStep with t backwards gave {status}")
        self.must_ok(fmu.terminate)
        status, _, _ = self.call(fmu.reset)
        self.counts["reset_after_terminate"] += 1
        if status == OK:   # a reset instance runs a full cycle again
            self.must_ok(fmu.setupExperiment, None, 0.0)
            self.must_ok(fmu.enterInitializationMode)
            self.must_ok(fmu.exitInitializationMode)
            self.must_ok(fmu.doStep, 0.0, self.dt)
            self.counts["reset_then_step_ok"] += 1
        self.after_terminate(fmu)

    # -- bad references: refused with a log naming the reference, never fmi2Fatal (F6)
    def refused_get(self, fn, vrs, missing, vr_bad):
        """A get with one unknown or wrong-type reference: fmi2OK, the placeholder for it, the
        real values for the others and an fmi2Error log naming it — or fmi2Error / fmi2Discard."""
        status, vals, logs = self.call(fn, vrs)
        self.counts["bad_reference_get"] += 1
        named = any(s == ERROR and str(vr_bad) in m for s, m in logs)
        if status in REFUSED and named:
            pass
        elif status != OK or not named:
            self.violate(f"{fn.__name__}({vrs}) gave {status}, logs {logs}: not refused naming {vr_bad}")
            return
        else:
            got = vals[vrs.index(vr_bad)]
            if not (got == missing or (isinstance(missing, float) and math.isnan(missing) and math.isnan(got))):
                self.violate(f"{fn.__name__}({vrs}) gave {got!r} for {vr_bad}, expected {missing!r}")
                return
        self.counts["bad_reference_get_refused"] += 1

    def refused_set(self, fn, vrs, values, vr_bad):
        status, _, logs = self.call(fn, vrs, values)
        self.counts["bad_reference_set"] += 1
        if self.refused_with_log(status, logs, str(vr_bad)):
            self.counts["bad_reference_set_refused"] += 1
        else:
            self.violate(f"{fn.__name__}({vrs}, {values}) gave {status}, logs {logs}: not refused naming {vr_bad}")

    def bad_references(self, fmu):
        bad = 99999
        real = self.outputs[0].valueReference
        flag = self.by_name["follow_scenario_schedules"].valueReference   # a Boolean
        name = self.by_name["scenario"].valueReference                    # a String
        self.refused_get(fmu.getReal, [bad], math.nan, bad)
        self.refused_get(fmu.getReal, [real, bad, real], math.nan, bad)
        self.refused_get(fmu.getReal, [flag], math.nan, flag)              # wrong type
        self.refused_get(fmu.getInteger, [bad], 0, bad)
        self.refused_get(fmu.getInteger, [real], 0, real)                  # no Integer variables
        self.refused_get(fmu.getBoolean, [bad], False, bad)
        self.refused_get(fmu.getBoolean, [real], False, real)
        self.refused_get(fmu.getString, [bad], b"", bad)
        self.refused_get(fmu.getString, [flag], b"", flag)
        self.refused_set(fmu.setReal, [bad], [1.0], bad)
        self.refused_set(fmu.setReal, [flag], [1.0], flag)
        self.refused_set(fmu.setInteger, [bad], [1], bad)
        self.refused_set(fmu.setBoolean, [bad], [True], bad)
        self.refused_set(fmu.setBoolean, [name], [True], name)
        self.refused_set(fmu.setString, [bad], ["x"], bad)
        self.refused_set(fmu.setString, [real], ["x"], real)
        # the good values in a mixed get are the same as alone; nothing was changed or blocked
        status, vals, _ = self.call(fmu.getReal, [real, bad, real])
        (alone,) = self.must_ok(fmu.getReal, [real])
        if status == OK and not (vals[0] == vals[2] == alone):
            self.violate(f"getReal([{real}, {bad}, {real}]) gave {vals}, alone {alone}")
        self.must_ok(fmu.doStep, 0.0, self.dt)
        self.counts["step_after_bad_references_ok"] += 1

    # -- once fmi2Fatal (docs/robustness.md F1, F3, F6), now refused: each on its own instance
    def known(self, case):
        fmu = self.new(initialise=case != "param_extreme_before_init")
        if case == "set_output":
            self.counts["set_output"] += 1
            self.call(fmu.setReal, [self.outputs[0].valueReference], [1.0])
        elif case == "bad_reference":
            self.bad_references(fmu)
        elif case == "param_extreme_before_init":
            self.counts["param_extreme_before_init"] += 1
            self.call(fmu.setReal, [self.by_name["mud.yield_stress"].valueReference], [8e5])
            self.call(fmu.setupExperiment, None, 0.0)
            self.call(fmu.enterInitializationMode)
            self.call(fmu.exitInitializationMode)
        self.call(fmu.doStep, 0.0, self.dt)
        fmu.freeInstance()

    def run(self, known=None):
        t0 = time.perf_counter()
        try:
            if known:
                self.known(known)
            else:
                self.phase_out_of_order()
                self.phase_inputs(self.sequences - self.sequences // 2, True)
                self.phase_inputs(self.sequences // 2, False)
                self.phase_parameters_after_init()
                self.phase_parameters_before_init()
        finally:
            shutil.rmtree(self.unzip, ignore_errors=True)
        return {"fmu": self.name, "wall_s": round(time.perf_counter() - t0, 2), "counts": dict(self.counts),
                "violations": self.violations}


def main(argv=None):
    ap = argparse.ArgumentParser(description="Fuzz one FMU through fmpy.")
    ap.add_argument("fmu")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sequences", type=int, default=40)
    ap.add_argument("--length", type=int, default=10)
    ap.add_argument("--known", choices=["set_output", "bad_reference", "param_extreme_before_init"])
    a = ap.parse_args(argv)
    summary = Fuzzer(a.fmu, a.seed, a.sequences, a.length).run(known=a.known)
    print("FUZZ-SUMMARY " + json.dumps(summary), flush=True)
    return 0


# ============================================================================ the tests

if __name__ != "__main__":
    import pytest

    pytest.importorskip("fmpy")
    pytest.importorskip("pythonfmu")
    sys.path.insert(0, str(ROOT))
    import build_fmu  # noqa: E402

    @pytest.fixture(scope="module")
    def fuzz_models(tmp_path_factory):
        out = tmp_path_factory.mktemp("fuzz_models")
        return {name: build_fmu.build(name, out) for name in FMU_NAMES}

    def _drive(path, *extra, timeout=300):
        proc = subprocess.run([sys.executable, __file__, str(path), *extra], capture_output=True, text=True,
                              timeout=timeout)
        lines = [line for line in proc.stdout.splitlines() if line.startswith("FUZZ-SUMMARY ")]
        summary = json.loads(lines[-1][len("FUZZ-SUMMARY "):]) if lines else None
        return proc, summary

    @pytest.mark.parametrize("name", FMU_NAMES)
    def test_fmu_fuzz(fuzz_models, name):
        proc, summary = _drive(fuzz_models[name], "--seed", str(FMU_NAMES.index(name) + 1),
                               "--sequences", str(SEQUENCES[name]))
        print(proc.stdout[-4000:])
        assert proc.returncode == 0, f"the importing process died: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        assert summary is not None, f"no summary printed\n{proc.stderr[-3000:]}"
        c = summary["counts"]
        assert summary["violations"] == [] and c.get("violations", 0) == 0, summary["violations"]
        assert c["sequences"] == c["recovered"] == SEQUENCES[name]
        assert c["step_valid_ok"] > 0 and c["step_valid_discarded_pending_refusal"] > 0
        assert c["set_bad_value"] == c["set_bad_value_refused"] > 0 or not c.get("set_bad_value")
        assert c["step_bad_size"] == c["step_bad_size_refused"] > 0
        assert c.get("step_odd_size_ok", 0) > 0   # shorter, between whole steps, 1e-300 s: taken
        assert c["set_parameter_after_init"] == c["set_parameter_after_init_refused"]
        assert c["set_parameter_bad_before_init"] == c["set_parameter_bad_before_init_refused"]
        assert c["set_scenario_bad"] == c["set_scenario_bad_refused"]
        assert c.get("step_ok_with_nonfinite_outputs", 0) == 0   # F5: such a step is discarded

    @pytest.mark.parametrize("case", ["set_output", "param_extreme_before_init", "bad_reference"])
    def test_fmu_known_fatal_cases(fuzz_models, case):
        proc, summary = _drive(fuzz_models["Bit"], "--known", case, timeout=120)
        assert proc.returncode == 0, f"exit {proc.returncode}"
        assert summary is not None and summary["counts"].get("violations", 0) == 0, summary
        c = summary["counts"]
        if case == "bad_reference":
            assert c["bad_reference_get"] == c["bad_reference_get_refused"] == 9
            assert c["bad_reference_set"] == c["bad_reference_set_refused"] == 7
            assert c["step_after_bad_references_ok"] == 1


if __name__ == "__main__":
    sys.exit(main())
