"""What every FMU slave of the project is made of: `unit_slave(UnitClass)` turns an FMU script's
`class Name(Fmi2Slave)` into a slave over a unit. It registers the unit's variables from its
table, forwards get/set/do_step to the unit, logs refused values with fmi2Error status naming the
variable and value, and saves the full solver state for get/set/serialize FMU state. The FMU
scripts in fmu_src/ only name their unit."""

import json
import math
import operator

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from drillsim.cosim.units import UnitError
from drillsim.monolithic import decode_float64, encode_float64

_KINDS = {"real": Real, "integer": Integer, "bool": Boolean, "string": String}
_MISSING = {"real": float("nan"), "integer": 0, "bool": False, "string": ""}


LOG_CATEGORIES = {
    "logStatusWarning": "Messages with fmi2Warning status.",
    "logStatusDiscard": "Messages with fmi2Discard status.",
    "logStatusError": "Messages with fmi2Error status: refused values and steps.",
    "logStatusFatal": "Messages with fmi2Fatal status.",
    "logAll": "All messages.",
}


class _SlaveMethods:
    """The methods every FMU class receives from unit_slave (a plain holder, never a base:
    pythonfmu's binary finds the slave class only as `class Name(Fmi2Slave):` in the script
    and mishandles references to classes derived further)."""

    def __init__(self, **kwargs):
        Fmi2Slave.__init__(self, **kwargs)
        self.unit = self.unit_class()
        self._refused = {}
        self.description = self.unit_class.DESCRIPTION
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=60.0, step_size=self.unit.dt)
        for v in self.unit_class.variables():
            self.register_variable(self._fmi_variable(v), nested=False)
        # the co-simulation's hot path: Real inputs and outputs by value reference, read and
        # checked here with the same rules as Unit.get/Unit.set (which every other case takes)
        by_name = {v.name: v for v in self.unit_class.variables()}
        self._real_io = {vr: by_name[var.name] for vr, var in self.vars.items()
                         if by_name[var.name].kind == "real" and by_name[var.name].causality in ("input", "output")}
        # Real inputs as (name, lowest, highest) for set_real's test, Var.refusal's rules inline
        inf = float("inf")
        self._real_inputs = {vr: (v.name, -inf if v.minimum is None else v.minimum,
                                  inf if v.maximum is None else v.maximum)
                             for vr, v in self._real_io.items() if v.causality == "input"}
        self._readers = {}    # tuple of value references -> get_real's reader of their values (_reader)
        self._plans = {}      # tuple of value references -> set_real's plan (_input_plan)

    def _fmi_variable(self, v):
        kind = _KINDS[v.kind]
        getter = (lambda name=v.name, kind=v.kind: self._get(name, kind))
        setter = (lambda value, name=v.name: self._set(name, value))
        if v.causality == "parameter":
            return kind(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                        initial=Fmi2Initial.exact, description=v.description, getter=getter, setter=setter)
        if v.causality == "calculatedParameter":
            return kind(v.name, causality=Fmi2Causality.calculatedParameter, variability=Fmi2Variability.fixed,
                        initial=Fmi2Initial.calculated, description=v.description, getter=getter, setter=setter)
        if v.causality == "input":
            variability = Fmi2Variability.continuous if v.kind == "real" else Fmi2Variability.discrete
            return kind(v.name, causality=Fmi2Causality.input, variability=variability,
                        description=v.description, getter=getter, setter=setter)
        return kind(v.name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                    initial=Fmi2Initial.calculated, description=v.description, getter=getter,
                    setter=setter)

    def _refuse(self, err):
        self.log(f"{self.instance_name}: {err}", Fmi2Status.error, "logStatusError")

    def _get(self, name, kind):
        # a getter must not raise either: with no steady state for the parameters the outputs
        # read NaN and the reason is logged (and every doStep is discarded)
        try:
            return self.unit.get(name)
        except UnitError as err:
            self._refused["initialisation"] = str(err)
            self._refuse(err)
            return _MISSING[kind]

    def _set(self, name, value):
        # pythonfmu reports any Python exception as fmi2Fatal and tears the instance down, so a
        # refused value is logged with fmi2Error status and the old value kept. A refused input
        # or (before initialisation) parameter discards every doStep until it gets a valid
        # value; an output, or a parameter after initialisation, is refused and changes nothing.
        try:
            self.unit.set(name, value)
        except UnitError as err:
            self._refuse(err)
            causality = self.unit.variable(name).causality
            if causality == "input" or (causality == "parameter" and not self.unit.initialised):
                self._refused[name] = str(err)
        else:
            self._refused.pop(name, None)

    def exit_initialization_mode(self):
        if not self.unit.parameters_set:
            # a host that passed none (OMSimulator passes no String start values) would otherwise
            # run the default scenario without a word
            self.log(f"{self.instance_name}: no parameter was set: running the default scenario "
                     f"{self.unit.parameters['scenario']!r} (choose one with `scenario_number` or `scenario`)",
                     Fmi2Status.warning, "logStatusWarning")
        try:
            self.unit.initialise()
        except Exception as err:  # UnitError, or a solver failure: never raise into pythonfmu
            self._refused["initialisation"] = str(err)
            self._refuse(err)

    def do_step(self, current_time, step_size):
        # a refused step leaves the instance as it was before it (fmi2Discard): the unit's
        # state is copied first (snapshot: plain copies, 0.1–2.3 µs) and put back
        if self._refused:
            self._refuse("step refused while these values stand refused: " + "; ".join(self._refused.values()))
            return False
        before = self.unit.snapshot()
        try:
            self.unit.step(current_time, step_size)
        except UnitError as err:
            self.unit.restore(before)
            self._refuse(err)
            return False
        except Exception as err:  # a solver failure must not take the host process down
            self.unit.restore(before)
            self._refuse(f"step at t = {current_time!r} s failed: {type(err).__name__}: {err}")
            return False
        bad = self.unit.nonfinite_outputs()
        if bad:
            shown = ", ".join(f"{name} = {float(self.unit.values[name])!r}" for name in bad[:4])
            more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
            self.unit.restore(before)
            self._refuse(f"step at t = {current_time!r} s (h = {step_size!r} s) discarded, non-finite "
                         f"outputs: {shown}{more}; the state before the step is kept")
            return False
        return True

    # pythonfmu's get_*/set_* index self.vars[vr] and raise on an unknown reference or a
    # variable of another type, which its binary reports as fmi2Fatal: log and go on instead
    def _variable(self, vr, kind):
        var = self.vars.get(vr)
        if var is None:
            self._refuse(f"value reference {vr!r}: no such variable")
        elif not isinstance(var, kind):
            self._refuse(f"value reference {vr!r} ({var.name}) is not of type {kind.__name__}")
            var = None
        return var

    def _get_values(self, vrs, kind, convert, missing):
        out = []
        for vr in vrs:
            var = self._variable(vr, kind)
            out.append(missing if var is None else convert(var.getter()))
        return out

    def _set_values(self, vrs, values, kind):
        for vr, value in zip(vrs, values):
            var = self._variable(vr, kind)
            if var is not None:
                var.setter(value)

    def get_real(self, vrs):
        unit = self.unit
        if unit._started:
            key = tuple(vrs)
            read = self._readers.get(key)
            if read is None:
                io = self._real_io
                names = tuple(io[vr].name for vr in key) if all(vr in io for vr in key) else ()
                read = _reader(names) if names or not key else False
                if len(self._readers) < 64:  # a host asks for a few fixed sets
                    self._readers[key] = read
            if read:
                return read(unit.values)
        return self._get_values(vrs, Real, float, float("nan"))

    def get_integer(self, vrs):
        return self._get_values(vrs, Integer, int, 0)

    def get_boolean(self, vrs):
        return self._get_values(vrs, Boolean, bool, False)

    def get_string(self, vrs):
        return self._get_values(vrs, String, str, "")

    def _input_plan(self, key):
        """(names, a picker of the bounded values, their lowest and highest values) when every
        reference of `key` is a Real input, else None; kept for the few fixed sets a host sets."""
        if key in self._plans:
            return self._plans[key]
        entries = [self._real_inputs.get(vr) for vr in key]
        plan = None
        if key and all(e is not None for e in entries):
            # only the bounded inputs need their bounds tested
            bounded = [k for k, e in enumerate(entries) if e[1] > -math.inf or e[2] < math.inf]
            pick = (operator.itemgetter(*bounded) if len(bounded) > 1 else
                    (lambda x, k=bounded[0]: (x[k],)) if bounded else (lambda x: ()))
            plan = (tuple(e[0] for e in entries), pick, tuple(entries[k][1] for k in bounded),
                    tuple(entries[k][2] for k in bounded))
        if plan is not None:
            self.unit.inputs_set.update(plan[0])   # once per set of inputs a host sets
        if len(self._plans) < 64:
            self._plans[key] = plan
        return plan

    def set_real(self, vrs, values):
        unit = self.unit
        if not (unit._started and not unit.terminated):
            return self._set_values(vrs, values, Real)
        store, refused = unit.values, self._refused
        plan = self._input_plan(tuple(vrs))
        if plan is not None:
            names, pick, lowest, highest = plan
            # pythonfmu's list of floats as it is (any numbers pass the tests below alike)
            floats = values if type(values) is list else list(values)
            total = sum(floats)
            # all within bounds and finite (a sum of finite numbers less itself is 0; nan and
            # ±inf fail a comparison or give nan): the whole set at once
            if total - total == 0.0 and all(map(operator.le, lowest, pick(floats))) and all(
                    map(operator.le, pick(floats), highest)):
                store.update(zip(names, floats))
                if refused:
                    for name in names:
                        refused.pop(name, None)
                return
        inputs = self._real_inputs
        for vr, value in zip(vrs, values):
            entry = inputs.get(vr)
            value = float(value)
            # within its bounds and finite (x − x is 0 for a finite x, nan for ±inf and nan)
            if entry is None or not (entry[1] <= value <= entry[2] and value - value == 0.0):
                self._set_values([vr], [value], Real)  # refused or not an input: the full rules
                continue
            store[entry[0]] = value
            unit.inputs_set.add(entry[0])
            if refused:
                refused.pop(entry[0], None)

    def set_integer(self, vrs, values):
        self._set_values(vrs, values, Integer)

    def set_boolean(self, vrs, values):
        self._set_values(vrs, values, Boolean)

    def set_string(self, vrs, values):
        self._set_values(vrs, values, String)

    def terminate(self):
        self.unit.terminate()

    # FMU state: a copy of everything that evolves (the unit's snapshot: plain array copies), so
    # that a master rolling steps back pays no encoding; only serialisation encodes it (JSON,
    # float64 buffers in base64)
    def _get_fmu_state(self):
        return {"parameters": dict(self.unit.parameters), "overrides": dict(self.unit.overrides),
                "initialised": self.unit.initialised, "snapshot": self.unit.snapshot()}

    def _set_fmu_state(self, state):
        if state["parameters"] != self.unit.parameters or state["overrides"] != self.unit.overrides:
            self.unit.parameters = dict(state["parameters"])
            self.unit.overrides = dict(state["overrides"])
            self.unit._configure()
        self.unit.initialised = bool(state["initialised"])
        self.unit._ensure_started()
        self.unit.restore(state["snapshot"])  # copies in: the same state can be set again

    @staticmethod
    def _fmu_state_to_bytes(state):
        doc = {k: state[k] for k in ("parameters", "overrides", "initialised")}
        snap = state["snapshot"]
        if isinstance(snap, tuple):  # a unit with a solver: (values, (step index, arrays))
            values, (step_index, arrays) = snap
            doc["solver"] = {"step_index": step_index,
                             "arrays": [[list(a.shape), encode_float64(a)] for a in arrays]}
        else:
            values = snap
        doc["values"] = values
        return json.dumps(doc).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(blob):
        doc = json.loads(blob.decode("utf-8"))
        snap = doc["values"]
        if "solver" in doc:
            arrays = [decode_float64(data, shape) for shape, data in doc["solver"]["arrays"]]
            snap = (snap, (doc["solver"]["step_index"], arrays))
        return {"parameters": doc["parameters"], "overrides": doc["overrides"],
                "initialised": doc["initialised"], "snapshot": snap}


def _reader(names):
    """get_real's reader of the values of `names` from a unit's values, as a list."""
    if len(names) == 1:
        name = names[0]
        return lambda values: [float(values[name])]
    getter = operator.itemgetter(*names) if names else (lambda values: ())
    # the units keep their Real values as floats (Python or numpy float64): listed as they are
    return lambda values: list(getter(values))


def unit_slave(unit):
    """Class decorator: make `class Name(Fmi2Slave)` in an FMU script a slave over `unit`."""
    def decorate(cls):
        cls.unit_class = unit
        cls.author = "drillsim"
        cls.license = "MIT"
        cls.version = "0.1.0"
        cls.log_categories = dict(LOG_CATEGORIES)
        for name, fn in vars(_SlaveMethods).items():
            if callable(fn) and not name.startswith("__") or name == "__init__":
                setattr(cls, name, fn)
        cls.__abstractmethods__ = frozenset()
        return cls
    return decorate
