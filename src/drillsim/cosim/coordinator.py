"""The drilling policy on top of the generic SSP master (drillsim.cosim.master): how the
drilling FMUs — the instances whose model is StringHydraulics, Drawworks, Pdm or Bit, and the
optional TopDrive, and which declare the solver's stage variables — are advanced together. The
top drive is a partner of the string like the drawworks (stepped before it, rolled back with it);
a system without one is stepped exactly as before. Any other FMU in the system is
stepped by the master's own rule, before the drilling instances (Gauss–Seidel) or beside them
(Jacobi), and is not rolled back by the iterative algorithm; a sampled controller among them
(SAMPLED: the Autodriller) is stepped, before them, only where one of its samples falls due.

Algorithms (docs/cosimulation.md):
- "jacobi": every FMU steps with the outputs of the previous communication point;
- "gauss-seidel": drawworks (→ top drive) → pdm → bit → string, each once, with the freshest outputs;
- "iterative": the step taken twice, all drilling FMUs rolled back through their FMU state between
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
import time

import numpy as np

from drillsim.cosim import ALGORITHMS, EXTRAPOLATIONS
from drillsim.cosim.fmi import CosimError, Instance  # noqa: F401  (the FMI layer, re-exported)
from drillsim.cosim.master import Master
from drillsim.cosim.subsystems import REQUIRED_ROLES, ROLES, result_sources
from drillsim.results import RESULT_COLUMNS
from drillsim.solver.heun import PREDICTED, PREDICTOR


# the drilling policy's roles (ROLES, REQUIRED_ROLES) and the results columns' sources are the
# subsystems' declarations (drillsim.cosim.subsystems, each unit's RESULTS)
# Gauss–Seidel: the partners at the top (each solved against the string's top waves alone), the
# motor and bit, then the string; a role the system lacks is left out
ORDER = ("drawworks", "top_drive", "pdm", "bit", "string")
TOP_PARTNERS = ("drawworks", "top_drive")
EXTRAPOLATED_SOURCE = "string"

# a sampled controller, by model identifier → its sample-period parameter (Coordinator._step_foreign)
SAMPLED = {"Autodriller": "autodriller.sample_period"}

#: results column → (role, variable, scale to drilling units) of the four-FMU system: its outputs'
#: and (no output carries them) its inputs' (subsystems.result_sources)
RESULT_SOURCES, RESULT_INPUTS = result_sources(REQUIRED_ROLES)


def drilling_roles(instances):
    """{role: instance name} of the instances the drilling policy drives: a drilling model that
    declares its stage variables (the string `_predicted` outputs, a partner `_predictor` ones)."""
    roles = {}
    for name, inst in instances.items():
        role = ROLES.get(inst.model_identifier)
        suffix = PREDICTED if role == "string" else PREDICTOR
        if role is None or not any(n.endswith(suffix) for n in inst.outputs_of_type("Real")):
            continue
        if role in roles:
            raise CosimError(f"two {inst.model_identifier} instances ({roles[role]}, {name}): the drilling "
                             f"policy couples one string to one set of partners")
        roles[role] = name
    return roles


class Coordinator(Master):
    """The drilling system's communication step (the algorithms above) over the master's
    instances and exchange; with fewer than all four required drilling roles the master's plain
    step."""

    ALGORITHMS = ALGORITHMS

    def __init__(self, ssd_path, *, scenario=None, parameters=None, algorithm="gauss-seidel",
                 extrapolation="linear", iterations=4, tolerance=1e-10, watch=()):
        if extrapolation not in EXTRAPOLATIONS:
            raise CosimError(f"unknown extrapolation {extrapolation!r}: choose one of {', '.join(EXTRAPOLATIONS)}")
        self.extrapolation = extrapolation
        self._string_before = None  # (values, step) of the string's previous communication point
        self.iterations = iterations
        self.tolerance = tolerance
        values = {} if scenario is None else {"scenario": scenario}
        values.update(parameters or {})
        super().__init__(ssd_path, parameters=values, algorithm=algorithm, watch=watch)
        try:
            self.step_size = self._solver_step()
        except BaseException:
            self.free()
            raise

    # -- the master's hooks
    def _adopt(self):
        self.roles = drilling_roles(self.instances)
        self.drilling = all(r in self.roles for r in REQUIRED_ROLES)
        self.sources = result_sources(self.roles)
        if self.algorithm == "iterative" and not self.drilling:
            raise CosimError("the iterative algorithm needs the four drilling FMUs (StringHydraulics, Drawworks, "
                             "Pdm, Bit); this system has " + (", ".join(sorted(self.roles)) or "none of them"))
        named = set(self.roles.values())
        self.foreign = [n for n in self.order if n not in named]
        self._unsloped = self._complete_partial_partners(named)
        self._due = {}

    def _complete_partial_partners(self, named):
        """A partner that offers only the physical variable a drilling FMU takes (a velocity,
        without its `_predictor` twin, slope or invariant) still couples, first order: its value
        also feeds the unconnected `_predictor` twin, and the unconnected slopes are set to 0 (the
        drilling FMU holds the value over the step instead of re-solving it against its waves).
        Returns {instance: [slope inputs to zero]}."""
        fed = {(b, bv) for _a, _av, b, bv in self.connections}
        zero = {}
        for a, av, b, bv in list(self.connections):
            if b not in named:
                continue
            inputs = {v.name for v in self.instances[b].md.modelVariables if v.causality == "input"}
            twin = bv + PREDICTOR
            if twin in inputs and (b, twin) not in fed:
                self.connections.append((a, av, b, twin))
                fed.add((b, twin))
            for slope in (bv + "_slope", bv + "_slope" + PREDICTOR):
                if slope in inputs and (b, slope) not in fed:
                    zero.setdefault(b, []).append(slope)
        return zero

    def _initialise(self, parameters):
        super()._initialise(parameters)
        t0 = self.system.start_time
        if self.drilling and "top_drive" in self.roles:
            # a TopDrive whose speed the string ignores would be stepped for nothing, its columns wrong
            string = self.instances[self.roles["string"]]
            if not string.get_typed(t0, ["top_drive_partner"])["top_drive_partner"]:
                raise CosimError(f"{self.roles['top_drive']}: a TopDrive in the system, but "
                                 f"{self.roles['string']}.top_drive_partner is false (the string's top would stay "
                                 f"the rotary table): bind it true on the string")
        for name, slopes in self._unsloped.items():
            self.instances[name].set_typed(t0, dict.fromkeys(slopes, 0.0))
        # the sampled controllers among the foreign FMUs, and their periods
        self._sampled = {}
        for name in self.foreign:
            inst = self.instances[name]
            parameter = SAMPLED.get(inst.model_identifier)
            if parameter is not None and inst.types.get(parameter) == "Real":
                self._sampled[name] = float(inst.get_values(t0, [parameter])[parameter])

    @property
    def stepping(self):
        """The order a Gauss–Seidel step takes the instances in: the foreign FMUs (in the
        connection graph's order), then the drilling ones (ORDER); else the master's order."""
        return self.foreign + self._order if self.drilling else list(self.order)

    def _watched(self):
        watched = list(self.watch)
        if self.drilling:
            watched += [(self.roles[role], var) for role, var, _scale in self.sources[0].values()]
        return watched

    def _extra_slots(self):
        return len(self.outputs.get(self.roles.get(EXTRAPOLATED_SOURCE), ())) if self.drilling else 0

    def _bind(self):
        """The master's exchange, and the drilling policy's view of it: the string's outputs
        extrapolated to the end of the step after every output in self.flat, and per instance
        the places its inputs come from with the string's `_predicted` waves taken from the
        extrapolated ones."""
        super()._bind()
        if not self.drilling:
            return
        string = self.roles[EXTRAPOLATED_SOURCE]
        source = self.outputs[string]
        at = self.offset[string]
        self._string = (at, at + len(source))
        self._extrapolated = len(self.flat) - len(source)
        self._gather_ext = {}
        for name in self.instances:
            ext = self.gather[name].copy()
            for k, (a, av, _bv) in enumerate(self.inputs[name]):
                if a == string and av.endswith(PREDICTED) and av[:-len(PREDICTED)] in source:
                    ext[k] = self._extrapolated + source.index(av[:-len(PREDICTED)])
            self._gather_ext[name] = ext
        # the string's outputs a repeated pass starts from: all but its `_predicted` waves
        self._string_restart = np.array([i for i, v in enumerate(source) if not v.endswith(PREDICTED)],
                                        dtype=np.intp)
        sources, inputs = self.sources
        sourced = [c for c in RESULT_COLUMNS[1:] if c in sources]
        self._result = (np.array([self.slot[(self.roles[role], var)] for role, var, _s in
                                  (sources[c] for c in sourced)], dtype=np.intp),
                        np.array([sources[c][2] for c in sourced]),
                        np.array([RESULT_COLUMNS.index(c) - 1 for c in sourced], dtype=np.intp),
                        [(self.instances[self.roles[role]], var, scale, RESULT_COLUMNS.index(c) - 1)
                         for c, (role, var, scale) in inputs.items()])
        self._order = [self.roles[r] for r in ORDER if r in self.roles]
        self._top = [self.roles[r] for r in TOP_PARTNERS if r in self.roles]

    def _solver_step(self):
        """The communication step the drilling FMUs ask for: their calculated `solver_step`, one
        for all (a disagreement means the SSP bound different parameters on them); else the
        system file's step, else None (the caller must give one)."""
        steps = {name: inst.get_values(0.0, ["solver_step"])["solver_step"]
                 for name, inst in self.instances.items() if inst.types.get("solver_step") == "Real"}
        if len(set(steps.values())) > 1:
            raise CosimError("the FMUs disagree on the solver step: " + ", ".join(
                f"{n} {v!r} s" for n, v in steps.items()))
        if steps:
            return next(iter(steps.values()))
        return self.system.step_size

    # -- the drilling step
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
        self.feed(t, name, self._gather_ext[name] if extrapolated else None)

    def _step_one(self, t, h, name, extrapolated):
        self._feed(t, name, extrapolated)
        self.advance(t, h, name)

    def _motor_and_bit(self, t, h, extrapolated):
        """The stiff motor–bit exchange iterated to a fixed point of both stages' bit speeds,
        bit and pdm rolled back through their FMU state between iterations. The first bit step
        takes the pdm's latest outputs as its guess (in a second pass, the first pass's)."""
        pdm_name, bit_name = self.roles["pdm"], self.roles["bit"]
        pdm, bit = self.instances[pdm_name], self.instances[bit_name]
        saved = (pdm.get_state(t), bit.get_state(t))
        try:
            previous = None
            for k in range(self.iterations):
                if k:
                    pdm.set_state(t, saved[0])
                    bit.set_state(t, saved[1])
                self._step_one(t, h, bit_name, extrapolated)
                self._step_one(t, h, pdm_name, extrapolated)
                speeds = (self.value(pdm_name, "bit_speed"), self.value(pdm_name, "bit_speed_predictor"))
                if previous is not None and all(abs(a - b) <= self.tolerance * (abs(a) + 1.0)
                                                for a, b in zip(speeds, previous)):
                    break
                previous = speeds
            else:  # not converged: the bit's final step takes the last speeds
                bit.set_state(t, saved[1])
                self._step_one(t, h, bit_name, extrapolated)
        finally:
            pdm.free_state(t, saved[0])
            bit.free_state(t, saved[1])

    def _step_foreign(self, t, h):
        """The FMUs outside the drilling roles, Gauss–Seidel, before the drilling ones. A sampled
        controller (SAMPLED: its sample period a parameter) is stepped only at the communication
        points where a sample of its falls due, over to the next such point: it takes its samples
        from the inputs at the start of a doStep and holds its outputs between them, so the
        offset it gives and the timing of its samples are those of stepping it every time, with
        one doStep per sample (docs/cosimulation.md)."""
        for name in self.foreign:
            period = self._sampled.get(name)
            if period is None:
                self.feed(t, name)
                self.advance(t, h, name)
                continue
            if t + 1e-6 * h < self._due.get(name, 0.0):
                continue
            # its next sample instant after those due by t, and the first communication point at it
            k = math.floor(t / period + 1e-9) + 1
            ahead = math.ceil(k * period / h - 1e-6) * h
            span = ahead - t if ahead > t + 1e-6 * h else h
            self.feed(t, name)
            self.advance(t, span, name)
            self._due[name] = t + span

    def step(self, t, h):
        """One communication step from t to t + h."""
        if not self.drilling:
            return Master.step(self, t, h)
        s0, s1 = self._string
        start = self.flat[s0:s1].copy()
        extrapolated = self._extrapolate(t, h, start)
        order = self._order
        if self.algorithm == "jacobi":
            for name in self.foreign:
                self.feed(t, name)
            for name in order:
                self._feed(t, name, extrapolated)
            for name in self.foreign:
                self.advance(t, h, name)
            for name in order:
                self.advance(t, h, name)
        elif self.algorithm == "gauss-seidel":
            if self.foreign:
                self._step_foreign(t, h)
            for name in order:
                self._step_one(t, h, name, extrapolated)
        else:
            if self.foreign:
                self._step_foreign(t, h)
            # pass 1 learns the string's predicted waves; pass 2 repeats the step with them
            drilling = [self.instances[n] for n in order]
            saved = [inst.get_state(t) for inst in drilling]
            try:
                for again in (False, True):
                    if again:
                        for inst, state in zip(drilling, saved):
                            inst.set_state(t, state)
                        restart = self._string_restart
                        self.flat[s0:s1][restart] = start[restart]
                    for name in self._top:
                        self._step_one(t, h, name, extrapolated and not again)
                    self._motor_and_bit(t, h, extrapolated and not again)
                    self._step_one(t, h, self.roles["string"], extrapolated and not again)
            finally:
                for inst, state in zip(drilling, saved):
                    inst.free_state(t, state)
        self._string_before = (start, h)

    def row(self, t):
        """A results row (RESULT_COLUMNS, drilling units) from the current outputs."""
        where, scale, column, inputs = self._result
        row = np.empty(len(RESULT_COLUMNS) - 1)
        row[column] = self.flat[where] * scale
        for inst, var, k, j in inputs:
            row[j] = inst.get_values(t, [var])[var] * k
        return [t] + row.tolist()


def cosimulate(ssd_path, *, scenario=None, t_end, step=None, algorithm="gauss-seidel", extrapolation="linear",
               parameters=None, output_interval=0.01, on_rows=None, on_outputs=None, progress=None):
    """Run the system of ssd_path (an .ssd or .ssp; a shipped scenario bound on every instance
    that takes one, unless None) to t_end with communication step `step` (default: the
    drilling FMUs' solver step, else the system file's). Results rows (RESULT_COLUMNS; only for a
    system with the four drilling FMUs) go to on_rows as they are made; every output by
    `instance.variable` to on_outputs (an OutputsCsv or anything with columns() and write()).
    Returns a summary."""
    t0 = time.perf_counter()
    coord = Coordinator(ssd_path, scenario=scenario, parameters=parameters, algorithm=algorithm,
                        extrapolation=extrapolation)
    try:
        h = coord.step_size if step is None else float(step)
        if h is None:
            raise CosimError("no communication step: none of the system's FMUs declares a solver_step and "
                             "the system file gives none; give one (--step)")
        if on_rows is not None and not coord.drilling:
            raise CosimError("results rows need the four drilling FMUs (StringHydraulics, Drawworks, Pdm, Bit); "
                             f"this system has {', '.join(sorted(coord.roles)) or 'none of them'}")
        n = int(round(t_end / h))
        every = max(1, int(round(output_interval / h)))
        if on_rows is not None:
            on_rows(np.array([coord.row(0.0)]))
        if on_outputs is not None:
            on_outputs.columns(["time"] + coord.recorded_names())
            on_outputs.write([[0.0] + coord.record(0.0)])
        chunk, recorded = [], []
        t_start = time.perf_counter()
        for k in range(n):
            t = k * h
            coord.step(t, h)
            if (k + 1) % every == 0:
                t_out = (k + 1) * h
                if on_rows is not None:
                    chunk.append(coord.row(t_out))
                if on_outputs is not None:
                    recorded.append([t_out] + coord.record(t_out))
                if len(chunk) >= 50:
                    on_rows(np.array(chunk))
                    chunk = []
                if len(recorded) >= 50:
                    on_outputs.write(recorded)
                    recorded = []
                if progress is not None:
                    progress(t_out)
        if chunk:
            on_rows(np.array(chunk))
        if recorded:
            on_outputs.write(recorded)
        wall = time.perf_counter() - t0
        return {"scenario": scenario, "algorithm": algorithm, "extrapolation": extrapolation, "step_s": h, "steps": n,
                "wall_time_s": wall, "wall_time_stepping_s": time.perf_counter() - t_start,
                "t_end_s": n * h, "instances": {name: inst.model_identifier for name, inst in coord.instances.items()},
                "stepping_order": coord.stepping}
    finally:
        coord.free()
