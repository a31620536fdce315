"""Ensembles: K runs that share one grid advanced together in one compiled call.

The runs lie side by side in every cell array, the run index innermost: column j·K + k holds
cell j of run k, so each row of U, aux, q, … is the K runs' cell 0, then their cell 1, …, and a
cell's neighbours are K columns away. The kernels (`solver.kernels`) take that stride from the
arrays' shapes (the faces have K more columns than the cells), so a single run is the K = 1 case
of the same kernels: the same operations on the same numbers, run by run, to the last bit.

What the runs share is what the kernels read as scalars: the parameters of `CELL_PARAMS`
(gravity, the scheme, the friction law and its table), the number of cells and the time step.
Everything else is per run: the cell and face constants (each run's own columns: the whole mud,
its equation of state and rheology, the friction factors, the survey),
the boundary state, the inputs and their schedules, the port laws and the parameters the
closures read (motor, bit, drawworks, controllers). The end closures are scalar laws; they
run one run at a time on each run's end columns (top: column k; bottom: N − K + k), through the
same `ports.close_top` / `close_bottom` as a single run.

`Ensemble(simulations)` packs `monolithic.Simulation`s that start together, advances them and
hands each its state back after every call, so each Simulation ends where its own single run
would be. A run whose state becomes non-finite stops (its rows end; the others go on).
"""

import numpy as np

from drillsim.jit import jit
from drillsim.solver import layout as L
from drillsim.solver.boundary import bottom_context, top_context
from drillsim.solver.kernels import cell_rates, interior_fluxes, reconstruct
from drillsim.solver.layout import N_BVEL_LAW, N_FACEVAL, Q_WI, Q_WO
from drillsim.solver.ports import close_bottom, close_top, sampled_laws
from drillsim.solver.stepper import (
    Workspace, boundary_update, corrector_fields, evaluate_inputs, finite_step, predictor_fields, write_row,
)

#: The parameters the cell kernels read (the rest only the closures): runs of one ensemble must
#: agree on these, on the friction table, the number of cells and the time step (grid_key;
#: tests/test_ensemble.py checks that the kernels read no other).
CELL_PARAMS = (L.P_G, L.P_NU, L.P_VREG, L.P_LIMITER, L.P_ORDER, L.P_FRICTION)


class EnsembleMismatch(ValueError):
    """Runs that cannot share an ensemble (different grids, cell parameters or time steps)."""


def to_lanes(blocks):
    """[K arrays (rows, n)] → one (rows, n·K) array, column j·K + k = blocks[k][:, j]."""
    stacked = np.stack([np.asarray(b, dtype=float) for b in blocks], axis=-1)
    return np.ascontiguousarray(stacked.reshape(stacked.shape[0], -1))


def from_lanes(a, lanes, k):
    """Run k's (rows, n) block of a lane array (a copy)."""
    return a.reshape(a.shape[0], -1, lanes)[:, :, k].copy()


def grid_key(model):
    """What runs must share to be advanced together (bytes; equal keys: one ensemble): the
    number of cells, the kernels' scalar parameters (CELL_PARAMS and the friction table), the
    time step and the output interval. The cell and face constants are each run's own columns,
    so they may differ (the mud, the friction factors, the survey)."""
    p = model.params
    return b"".join((np.int64(model.cells.shape[1]).tobytes(), p[list(CELL_PARAMS)].tobytes(),
                     p[L.N_PARAM:].tobytes(), np.float64(model.dt).tobytes(),
                     np.int64(model.out_every).tobytes()))


@jit   # not inlined: numba's inliner refuses a first-class function (the element) inside it
def _stage(U, rho, bstate, inputs, dt, ports, bvel, law, element, element_params, cells, faces, params,
           run_params, alive, aux, q, slope, sigma, q_left, q_right, flux, dudt, face_top, face_bottom,
           bstate_new, diag, ctx_top, ctx_bottom, bitlaw, nozzle, net):
    """stepper.evaluate_stage for K runs side by side: the reconstruction over all columns, each
    run's two closures on its end columns, the interior Riemann solutions and the cell rates.
    net[k]: run k's net mass flux into the well."""
    n = U.shape[1]
    runs = bstate.shape[0]
    for k in range(runs):
        for b in range(bstate.shape[1]):
            bstate_new[k, b] = bstate[k, b]
    reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right)
    for k in range(runs):
        if alive[k]:
            top_context(U, q_left, aux, cells, faces, ctx_top[k], k)
            bottom_context(U, q_right, aux, cells, faces, ctx_bottom[k], k)
            close_top(ports[k], ctx_top[k], run_params[k], inputs[k], bstate[k], dt, bstate_new[k],
                      face_top[k], diag[k], bvel[k], law, element, element_params)
            close_bottom(ports[k], ctx_bottom[k], run_params[k], inputs[k], bstate[k], dt, bstate_new[k],
                         face_bottom[k], diag[k], bitlaw[k], nozzle[k], bvel[k], law)
        for f in range(N_FACEVAL):
            flux[f, k] = face_top[k, f] if alive[k] else np.nan
            flux[f, n + k] = face_bottom[k, f] if alive[k] else np.nan
    interior_fluxes(U, q_left, q_right, aux, cells, faces, params, flux)
    cell_rates(U, flux, slope, aux, cells, faces, params, dudt)
    for k in range(runs):
        net[k] = (flux[Q_WI, k] + flux[Q_WO, k]) - (flux[Q_WI, n + k] + flux[Q_WO, n + k])


@jit
def step_lanes(U, rho, bstate, inputs, dt, ports, bvel, element, element_params, cells, faces, params,
               run_params, alive, aux, q, slope, sigma, q_left, q_right, flux, dudt, u1, face_top, face_bottom,
               b1, b2, diag, totals, ctx_top, ctx_bottom, bitlaw, nozzle, net1, net2):
    """stepper.step for K runs side by side: one Heun step, in place on U and bstate, of the same
    pieces (the stages' fields and each run's boundary update are stepper's)."""
    _stage(U, rho, bstate, inputs, dt, ports, bvel, 0, element, element_params, cells, faces, params,
           run_params, alive, aux, q, slope, sigma, q_left, q_right, flux, dudt, face_top, face_bottom, b1, diag,
           ctx_top, ctx_bottom, bitlaw, nozzle, net1)
    predictor_fields(U, dudt, dt, u1)
    _stage(u1, rho, b1, inputs, dt, ports, bvel, N_BVEL_LAW, element, element_params, cells, faces, params,
           run_params, alive, aux, q, slope, sigma, q_left, q_right, flux, dudt, face_top, face_bottom, b2, diag,
           ctx_top, ctx_bottom, bitlaw, nozzle, net2)
    corrector_fields(U, u1, dudt, dt)
    for k in range(bstate.shape[0]):
        boundary_update(bstate[k], b2[k], totals[k], dt, net1[k], net2[k])


@jit
def advance_lanes(U, rho, bstate, t0, step_index, n_steps, dt, out_every, ports, bvel, element, element_params,
                  cells, faces, params, run_params, sched_keys, sched_values, sched_len, sched_kind, control_base,
                  inputs, alive, rows, aux, q, slope, sigma, q_left, q_right, flux, dudt, u1, face_top,
                  face_bottom, b1, b2, diag, totals, ctx_top, ctx_bottom, bitlaw, nozzle, net1, net2, out):
    """stepper.advance for K runs side by side, the inputs following each run's schedules: after
    every out_every-th step write run k's (t, diag..., bstate...) into out[k, rows[k]]. A run
    whose state becomes non-finite leaves `alive` (rows[k] then counts the rows it wrote)."""
    runs = bstate.shape[0]
    for s in range(n_steps):
        t = t0 + (step_index + s) * dt
        for k in range(runs):
            if alive[k]:
                evaluate_inputs(t, bstate[k], sched_keys[k], sched_values[k], sched_len[k], sched_kind[k],
                                control_base[k], inputs[k])
                sampled_laws(t, dt, bstate[k], diag[k], run_params[k], sched_keys[k], sched_values[k],
                             sched_len[k])
        step_lanes(U, rho, bstate, inputs, dt, ports, bvel, element, element_params, cells, faces, params,
                   run_params, alive, aux, q, slope, sigma, q_left, q_right, flux, dudt, u1, face_top,
                   face_bottom, b1, b2, diag, totals, ctx_top, ctx_bottom, bitlaw, nozzle, net1, net2)
        due = (step_index + s + 1) % out_every == 0
        for k in range(runs):
            if not alive[k]:
                continue
            if not finite_step(diag[k], U, k):
                alive[k] = False
                continue
            if due:
                write_row(out[k], rows[k], t0 + (step_index + s + 1) * dt, diag[k], bstate[k])
                rows[k] += 1


def _padded(tables):
    """Schedule tables of different lengths as one (K, rows, longest) array."""
    longest = max(t.shape[1] for t in tables)
    out = np.zeros((len(tables), tables[0].shape[0], longest))
    for k, t in enumerate(tables):
        out[k, :, :t.shape[1]] = t
        out[k, :, t.shape[1]:] = t[:, -1:]   # never read: schedule_value stops at sched_len
    return out


class Ensemble:
    """Simulations that share one grid, advanced together (the run index innermost)."""

    def __init__(self, simulations):
        sims = list(simulations)
        if not sims:
            raise EnsembleMismatch("an ensemble needs at least one run")
        first = sims[0]
        key = grid_key(first.model)
        for i, sim in enumerate(sims[1:], start=1):
            if grid_key(sim.model) != key:
                raise EnsembleMismatch(
                    f"run {i} does not share run 0's grid (number of cells, the scheme, the friction "
                    "law and its table, the time step): it needs its own ensemble")
            if sim.step_index != first.step_index or sim.time_offset[0] != first.time_offset[0]:
                raise EnsembleMismatch(f"run {i} is at t = {sim.time} s, run 0 at t = {first.time} s")
            if not sim.follow_schedules:
                raise EnsembleMismatch(f"run {i} holds its inputs: an ensemble follows the schedules")
            if sim.element is not first.element or not np.array_equal(sim.element_params, first.element_params):
                raise EnsembleMismatch(f"run {i} has another top port element than run 0 (or other parameters): "
                                       "the runs of an ensemble share theirs")
        if not first.follow_schedules:
            raise EnsembleMismatch("run 0 holds its inputs: an ensemble follows the schedules")
        self.sims = sims
        self.lanes = lanes = len(sims)
        m = first.model
        self.n_cells = n = m.n_cells
        self.dt = m.dt
        self.out_every = m.out_every
        self.cells = to_lanes([s.model.cells for s in sims])
        self.faces = to_lanes([s.model.faces for s in sims])
        self.params = m.params.copy()
        self.run_params = np.ascontiguousarray(np.stack([s.model.params for s in sims]))
        self.sched_keys = _padded([s.model.sched_keys for s in sims])
        self.sched_values = _padded([s.model.sched_values for s in sims])
        self.sched_len = np.ascontiguousarray(np.stack([s.model.sched_len for s in sims]))
        self.sched_kind = np.ascontiguousarray(np.stack([s.model.sched_kind for s in sims]))
        self.control_base = np.array([float(s.steady.control_base) for s in sims])
        self.ports = np.ascontiguousarray(np.stack([s.ports for s in sims]))
        self.element, self.element_params = first.element, first.element_params
        self.alive = np.ones(lanes, dtype=np.bool_)
        self.failed_at = [None] * lanes    # the start of the advance in which a run became non-finite
        self._pack()
        ws = Workspace(n, lanes)   # the cell arrays of all the runs; the per-run ones below
        self.aux, self.q, self.slope, self.sigma = ws.aux, ws.q, ws.slope, ws.sigma
        self.q_left, self.q_right, self.flux, self.dudt, self.u1 = ws.q_left, ws.q_right, ws.flux, ws.dudt, ws.u1
        self.face_top = np.zeros((lanes, N_FACEVAL))
        self.face_bottom = np.zeros((lanes, N_FACEVAL))
        self.b1 = np.zeros((lanes, L.N_BSTATE))
        self.b2 = np.zeros((lanes, L.N_BSTATE))
        self.ctx_top = np.zeros((lanes, L.N_CONTEXT))
        self.ctx_bottom = np.zeros((lanes, L.N_CONTEXT))
        self.net1 = np.zeros(lanes)
        self.net2 = np.zeros(lanes)

    def _pack(self):
        sims = self.sims
        self.U = to_lanes([s.U for s in sims])
        self.rho = to_lanes([s.rho for s in sims])
        self.bstate = np.stack([s.bstate for s in sims])
        self.inputs = np.stack([s.ws.inputs for s in sims])
        self.diag = np.stack([s.ws.diag for s in sims])
        self.totals = np.stack([s.ws.totals for s in sims])
        self.bvel = np.stack([s.ws.bvel for s in sims])
        self.bitlaw = np.stack([s.ws.bitlaw for s in sims])
        self.nozzle = np.stack([s.ws.nozzle for s in sims])

    def _unpack(self, n_steps):
        """Each Simulation's state from its lanes: where its single run would be."""
        for k, s in enumerate(self.sims):
            s.U[...] = from_lanes(self.U, self.lanes, k)
            s.rho[...] = from_lanes(self.rho, self.lanes, k)
            s.bstate[...] = self.bstate[k]
            s.ws.inputs[...] = self.inputs[k]
            s.ws.diag[...] = self.diag[k]
            s.ws.totals[...] = self.totals[k]
            s.ws.bitlaw[...] = self.bitlaw[k]
            s.ws.nozzle[...] = self.nozzle[k]
            s.step_index += n_steps

    @property
    def time(self):
        return self.sims[0].time

    def advance(self, n_steps, out_every=None):
        """Advance every run n_steps; returns one array of output rows (t, diag, bstate) per run,
        written every out_every steps (default: the scenario's output interval). A run that
        became non-finite returns the rows it wrote before; failed_at[k] tells when."""
        every = self.out_every if out_every is None else out_every
        first = self.sims[0]
        step0 = first.step_index
        n_rows = (step0 + n_steps) // every - step0 // every
        out = np.zeros((self.lanes, max(n_rows, 1), L.N_ROW))
        rows = np.zeros(self.lanes, dtype=np.int64)
        was_alive = self.alive.copy()
        advance_lanes(self.U, self.rho, self.bstate, first.time_offset[0], step0, n_steps, self.dt, every,
                      self.ports, self.bvel, self.element, self.element_params, self.cells, self.faces,
                      self.params, self.run_params,
                      self.sched_keys, self.sched_values, self.sched_len, self.sched_kind, self.control_base,
                      self.inputs, self.alive, rows, self.aux, self.q, self.slope, self.sigma, self.q_left,
                      self.q_right, self.flux, self.dudt, self.u1, self.face_top, self.face_bottom, self.b1,
                      self.b2, self.diag, self.totals, self.ctx_top, self.ctx_bottom, self.bitlaw,
                      self.nozzle, self.net1, self.net2, out)
        t_start = first.time
        self._unpack(n_steps)
        result = []
        for k, s in enumerate(self.sims):
            r = int(rows[k])
            if was_alive[k] and not self.alive[k]:
                self.failed_at[k] = t_start   # as a single run reports it: the chunk's start
            if r:
                s.last_row = out[k, r - 1].copy()
            result.append(out[k, :r])
        return result
