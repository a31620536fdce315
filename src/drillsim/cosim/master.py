"""A generic SSP master: any SSD or .ssp, any co-simulation FMUs in it.

It instantiates every component through fmpy, binds the SSD's parameters and the caller's (by
component path `instance.variable`, or by a bare name on every instance that declares it),
checks the connections against the modelDescriptions, and advances the system with a fixed
communication step, Jacobi or Gauss–Seidel in the order the connection graph gives, recording
every output by `instance.variable`. It knows nothing of drilling: the drilling policy
(drillsim.cosim.coordinator) drives the instances that declare the solver's stage variables on
top of the exchange kept here.

The exchange: the Real outputs that feed a connection (and those a caller asks to watch) are
read after every doStep straight into one flat array; each instance's Real inputs are gathered
from it by index. Connections of other types go through fmpy's typed calls.
"""

import shutil

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import fmi2True

from drillsim.cosim.fmi import CosimError, Instance
from drillsim.cosim.ssp import SystemFileError, check_connections, read_system

MASTER_ALGORITHMS = ("gauss-seidel", "jacobi")


def stepping_order(names, connections):
    """Instances in the order a Gauss–Seidel pass steps them: the strongly connected groups of
    the connection graph (Tarjan) in topological order (sources first), each group in the SSD's
    order. Returns a list of groups (lists of names)."""
    index = {n: i for i, n in enumerate(names)}
    edges = {n: [] for n in names}
    for a, _av, b, _bv in connections:
        if a != b and b not in edges[a]:
            edges[a].append(b)
    counter, stack, on_stack = [0], [], set()
    low, number, groups = {}, {}, []

    def visit(v):  # recursion depth is the number of instances: a handful
        number[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in number:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], number[w])
        if low[v] == number[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            groups.append(sorted(group, key=index.__getitem__))
    for v in names:
        if v not in number:
            visit(v)
    return groups[::-1]  # Tarjan finds sinks first


def split_parameters(parameters, instances):
    """{instance: {variable: value}} from the caller's parameters: `instance.variable` when
    `instance` is a component that declares `variable`, else a bare variable name set on every
    instance that declares it. A name no instance declares is refused."""
    per = {name: {} for name in instances}
    for key, value in (parameters or {}).items():
        head, dot, tail = key.partition(".")
        if dot and head in instances and tail in instances[head].vr:
            per[head][tail] = value
            continue
        hit = [name for name, inst in instances.items() if key in inst.vr]
        if not hit:
            raise CosimError(f"parameter {key!r}: no component declares it (give it as instance.variable "
                             f"with one of {', '.join(instances)})")
        for name in hit:
            per[name][key] = value
    return per


class Master:
    """The instances of one SSP system, their exchange, and a communication step."""

    ALGORITHMS = MASTER_ALGORITHMS

    def __init__(self, system_path, *, parameters=None, algorithm="gauss-seidel", watch=()):
        if algorithm not in self.ALGORITHMS:
            raise CosimError(f"unknown algorithm {algorithm!r}: choose one of {', '.join(self.ALGORITHMS)}")
        self.algorithm = algorithm
        self.watch = tuple(watch)
        self.instances = {}
        self._unzipped = []
        self.system = read_system(system_path)
        try:
            self._load()
            self.groups = stepping_order(list(self.instances), self.connections)
            self.order = [n for group in self.groups for n in group]
            self._adopt()
            self._initialise(parameters)
            self._bind()
            for inst in self.instances.values():
                inst.get_outputs(0.0)
        except BaseException:
            self.free()
            raise

    def _adopt(self):
        """A policy's hook: look at the loaded instances before they are initialised."""

    # -- set-up
    def _load(self):
        descriptions = {}
        for name, comp in self.system.components.items():
            try:
                descriptions[name] = read_model_description(str(comp.fmu))
            except Exception as err:
                raise SystemFileError(f"component {name!r}: {comp.fmu} is not a readable FMU: {err}") from None
        problems = check_connections(self.system, descriptions)
        if problems:
            raise SystemFileError("; ".join(problems))
        self.connections = list(self.system.connections)
        for name, comp in self.system.components.items():
            unzip = extract(str(comp.fmu))
            self._unzipped.append(unzip)
            self.instances[name] = Instance(name, comp.fmu, unzip, model_description=descriptions[name])

    def _initialise(self, parameters):
        extra = split_parameters(parameters, self.instances)
        t0 = self.system.start_time
        for name, inst in self.instances.items():
            inst.instantiate()
            inst.call(t0, "setupExperiment", None, t0)
            inst.call(t0, "enterInitializationMode")
            values = dict(self.system.components[name].parameters)
            values.update(extra[name])
            for k, v in values.items():
                inst.set_parameter(t0, k, v)
            inst.call(t0, "exitInitializationMode")
            if inst.refused():
                raise CosimError(f"{name}: refused at initialisation: {inst.refused()[-1][2]}")

    def _bind(self):
        """Flat Real exchange: the outputs that feed a connection or are watched, per instance
        side by side in self.flat; each instance's Real inputs as indices into it."""
        self.inputs = {name: [] for name in self.instances}
        self.other_inputs = {name: [] for name in self.instances}   # non-Real connections
        for a, av, b, bv in self.connections:
            target = self.inputs if self.instances[b].types[bv] == "Real" else self.other_inputs
            target[b].append((a, av, bv))
        outputs = {name: [] for name in self.instances}
        for a, av, b, _bv in self.connections:
            if self.instances[b].types[_bv] == "Real" and av not in outputs[a]:
                outputs[a].append(av)
        for name, var in self._watched():
            if var not in outputs[name]:
                outputs[name].append(var)
        self.outputs = {name: tuple(sorted(names)) for name, names in outputs.items()}
        self.offset, start = {}, 0
        for name in self.instances:
            self.offset[name] = start
            start += len(self.outputs[name])
        self.flat = np.zeros(start + self._extra_slots())
        self.slot = {(name, var): self.offset[name] + i
                     for name, names in self.outputs.items() for i, var in enumerate(names)}
        self.gather = {name: np.array([self.slot[(a, av)] for a, av, _bv in ins], dtype=np.intp)
                       for name, ins in self.inputs.items()}
        for name, inst in self.instances.items():
            inst.bind([bv for _a, _av, bv in self.inputs[name]], self.outputs[name], self.flat, self.offset[name])

    def _watched(self):
        """(instance, variable) outputs exchanged every step beside the connected ones."""
        return self.watch

    def _extra_slots(self):
        """Room after the outputs in self.flat for what a policy derives from them."""
        return 0

    # -- one communication step
    def value(self, name, var):
        """The latest exchanged output `var` of instance `name`."""
        return float(self.flat[self.slot[(name, var)]])

    def feed(self, t, name, gather=None):
        """Set the inputs of `name` from the latest outputs (the Real ones through `gather`,
        default the plain one)."""
        inst = self.instances[name]
        self.flat.take(self.gather[name] if gather is None else gather, out=inst.inputs)
        inst.set_inputs(t)
        others = self.other_inputs[name]
        if others:
            got = {}
            for a, av, bv in others:
                got[bv] = self.instances[a].get_typed(t, [av])[av]
            inst.set_typed(t, got)

    def advance(self, t, h, name):
        """doStep of `name` from t to t + h, and its exchanged outputs read back."""
        inst = self.instances[name]
        inst.call(t, "fmi2DoStep", inst.component, t, h, fmi2True)
        inst.get_outputs(t + h)

    def step(self, t, h, names=None):
        """One communication step of `names` (default every instance) in stepping order."""
        names = self.order if names is None else names
        if self.algorithm == "jacobi":
            for name in names:
                self.feed(t, name)
            for name in names:
                self.advance(t, h, name)
        else:
            for name in names:
                self.feed(t, name)
                self.advance(t, h, name)

    # -- recording
    def recorded_names(self):
        """Every Real, Integer and Boolean output as `instance.variable`, instance by instance."""
        return [f"{name}.{var}" for name, inst in self.instances.items()
                for var in inst.outputs_of_type("Real", "Integer", "Enumeration", "Boolean")]

    def record(self, t):
        """The current value of every output in recorded_names' order (Booleans as 0/1)."""
        row = []
        for name, inst in self.instances.items():
            names = inst.outputs_of_type("Real", "Integer", "Enumeration", "Boolean")
            if names:
                got = inst.get_typed(t, names)
                row.extend(float(got[k]) for k in names)
        return row

    def free(self):
        for inst in getattr(self, "instances", {}).values():
            inst.free()
        for d in getattr(self, "_unzipped", []):
            shutil.rmtree(d, ignore_errors=True)
        self._unzipped = []
        system = getattr(self, "system", None)
        if system is not None:
            system.close()


class OutputsCsv:
    """Every recorded output as CSV, a column per `instance.variable`, written as rows come."""

    def __init__(self, path):
        self.path = path
        self._file = None

    def __enter__(self):
        self._file = open(self.path, "w", newline="")
        return self

    def __exit__(self, *exc):
        self._file.close()

    def columns(self, names):
        self._file.write(",".join(names) + "\n")

    def write(self, rows):
        self._file.writelines(",".join(repr(float(v)) for v in row) + "\n" for row in rows)
        self._file.flush()
