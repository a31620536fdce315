"""Time stepper: two-stage strong-stability-preserving Runge–Kutta (Heun) over the
reconstruction, closures and cell rates. Knows fields, fluxes and closures, not drilling.

    U¹ = Uⁿ + Δt L(Uⁿ),   Uⁿ⁺¹ = ½ (Uⁿ + U¹ + Δt L(U¹))

The boundary ODE states (rotor, drum, brake, positions) follow the same two stages; each stage
advances them by backward Euler inside the closures, so the stiff boundary laws stay stable at
the step the interior waves allow.
"""

import numpy as np

from drillsim.jit import jit, jit_inline
from drillsim.solver.boundary import bottom_context, top_context
from drillsim.solver.kernels import N_AUX, cell_rates, interface_fluxes, reconstruct
from drillsim.solver.layout import (
    B_BIT_DEPTH, B_HOLE_DEPTH, B_MOTOR_TORQUE, D_BIT_SPEED, D_HOOK, D_QREL, D_WOB, IN_BWG, IN_E,
    IN_OMG, IN_PG, IN_QG, KIND_TIME, N_BITLAW, N_BSTATE, N_BVEL, N_CONTEXT, N_BVEL_LAW,
    N_DIAG, N_INPUT, N_NOZZLE, N_RECON, Q_WI, Q_WO, S_BWG, S_E, S_OMG, S_PG, S_QG, U_AX, V_I,
)
from drillsim.solver.heun import heun_state
from drillsim.solver.schedule import schedule_value
from drillsim.solver.ports import close_bottom, close_top, sampled_laws



class Workspace:
    """Scratch arrays of one stepper, allocated once (the inner loop allocates nothing). With
    `lanes` runs side by side (solver.ensemble) the cell arrays hold n_cells · lanes columns and
    the faces lanes more; the ensemble keeps its per-run small arrays itself."""

    def __init__(self, n_cells, lanes=1):
        n = n_cells * lanes
        self.aux = np.zeros((N_AUX, n))
        self.q = np.zeros((N_RECON, n))
        self.slope = np.zeros((N_RECON, n))
        self.sigma = np.zeros((N_RECON, n))
        self.q_left = np.zeros((N_RECON, n))
        self.q_right = np.zeros((N_RECON, n))
        self.flux = np.zeros((N_RECON, n + lanes))
        self.dudt = np.zeros((8, n))
        self.u1 = np.zeros((8, n))
        self.face_top = np.zeros(N_RECON)
        self.face_bottom = np.zeros(N_RECON)
        self.b1 = np.zeros(N_BSTATE)
        self.b2 = np.zeros(N_BSTATE)
        self.diag = np.zeros(N_DIAG)
        self.inputs = np.zeros(N_INPUT)
        self.totals = np.zeros(2)  # [mass pumped in − mass out at surface, steps taken]
        self.ctx_top = np.zeros(N_CONTEXT)
        self.ctx_bottom = np.zeros(N_CONTEXT)
        self.bitlaw = np.zeros(N_BITLAW)
        self.nozzle = np.zeros(N_NOZZLE)
        self.bvel = np.zeros(N_BVEL)

    def arrays(self):
        """The scratch arrays in the order step() and advance() take them."""
        return (self.aux, self.q, self.slope, self.sigma, self.q_left, self.q_right, self.flux,
                self.dudt, self.u1, self.face_top, self.face_bottom, self.b1, self.b2, self.diag,
                self.totals, self.ctx_top, self.ctx_bottom, self.bitlaw, self.nozzle)


@jit_inline
def evaluate_stage(U, rho, bstate, inputs, dt, ports, bvel, law, element, element_params, cells, faces,
                   params, aux, q, slope, sigma, q_left, q_right, flux, dudt, face_top, face_bottom,
                   bstate_new, diag, ctx_top, ctx_bottom, bitlaw, nozzle):
    """L(U): reconstruct, close both ends with the port laws registered in `ports` (advancing
    the boundary ODEs into bstate_new), solve the interior Riemann problems and form dU/dt.
    Returns the net mass flux into the well. A partner's velocity law is the set of bvel
    starting at `law` (0: the predictor stage's, N_BVEL_LAW: the corrector stage's)."""
    for k in range(bstate.shape[0]):
        bstate_new[k] = bstate[k]
    reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right)
    top_context(U, q_left, aux, cells, faces, ctx_top)
    bottom_context(U, q_right, aux, cells, faces, ctx_bottom)
    close_top(ports, ctx_top, params, inputs, bstate, dt, bstate_new, face_top, diag, bvel, law, element,
              element_params)
    close_bottom(ports, ctx_bottom, params, inputs, bstate, dt, bstate_new, face_bottom, diag, bitlaw,
                 nozzle, bvel, law)
    interface_fluxes(U, q_left, q_right, aux, cells, faces, params, face_top, face_bottom, flux)
    cell_rates(U, flux, slope, aux, cells, faces, params, dudt)
    n = U.shape[1]
    return (flux[Q_WI, 0] + flux[Q_WO, 0]) - (flux[Q_WI, n] + flux[Q_WO, n])


@jit_inline
def predictor_fields(U, dudt, dt, u1):
    """U¹ = Uⁿ + Δt L(Uⁿ): the predictor stage's state."""
    nf, n = U.shape
    for k in range(nf):
        for j in range(n):
            u1[k, j] = U[k, j] + dt * dudt[k, j]


@jit_inline
def corrector_fields(U, u1, dudt, dt):
    """Uⁿ⁺¹ = ½ (Uⁿ + U¹ + Δt L(U¹)), in place on U."""
    nf, n = U.shape
    for k in range(nf):
        for j in range(n):
            U[k, j] = 0.5 * (U[k, j] + u1[k, j] + dt * dudt[k, j])


@jit_inline
def boundary_update(bstate, b2, totals, dt, f1, f2):
    """The boundary state's new values from the corrector stage's (heun_state; the motor torque
    is the corrector's, the hole depth never decreases) and the mass crossing the surface."""
    hole_old = bstate[B_HOLE_DEPTH]
    for k in range(bstate.shape[0]):
        bstate[k] = heun_state(bstate[k], b2[k])
    bstate[B_MOTOR_TORQUE] = b2[B_MOTOR_TORQUE]
    bstate[B_HOLE_DEPTH] = max(hole_old, bstate[B_BIT_DEPTH])
    totals[0] += 0.5 * dt * (f1 + f2)
    totals[1] += 1.0


@jit
def step(U, rho, bstate, inputs, dt, ports, bvel, element, element_params, cells, faces, params, aux, q,
         slope, sigma, q_left, q_right, flux, dudt, u1, face_top, face_bottom, b1, b2, diag, totals,
         ctx_top, ctx_bottom, bitlaw, nozzle):
    """One Heun step, in place on U and bstate, of the string closed by the port laws registered
    in `ports` (ports.system_ports: the whole system; ports.string_alone_ports: the string with
    its partners' velocity laws), the top torsion law through the port `element` (solver.elements)."""
    f1 = evaluate_stage(U, rho, bstate, inputs, dt, ports, bvel, 0, element, element_params, cells, faces,
                        params, aux, q, slope, sigma, q_left, q_right, flux, dudt, face_top, face_bottom,
                        b1, diag, ctx_top, ctx_bottom, bitlaw, nozzle)
    predictor_fields(U, dudt, dt, u1)
    f2 = evaluate_stage(u1, rho, b1, inputs, dt, ports, bvel, N_BVEL_LAW, element, element_params, cells,
                        faces, params, aux, q, slope, sigma, q_left, q_right, flux, dudt, face_top,
                        face_bottom, b2, diag, ctx_top, ctx_bottom, bitlaw, nozzle)
    corrector_fields(U, u1, dudt, dt)
    boundary_update(bstate, b2, totals, dt, f1, f2)


@jit
def evaluate_inputs(t, bstate, sched_keys, sched_values, sched_len, sched_kind, control_base, inputs):
    """Surface controls and rock energy at time t (depth schedules follow the hole depth)."""
    rows = (S_QG, S_PG, S_OMG, S_BWG, S_E)
    slots = (IN_QG, IN_PG, IN_OMG, IN_BWG, IN_E)
    for r in range(5):
        x = t if sched_kind[rows[r]] == KIND_TIME else bstate[B_HOLE_DEPTH]
        inputs[slots[r]] = schedule_value(sched_keys, sched_values, sched_len, rows[r], x)
    inputs[IN_BWG] += control_base


@jit
def advance(U, rho, bstate, t0, step_index, n_steps, dt, out_every, ports, bvel, element, element_params,
            follow_schedules, cells, faces, params, sched_keys, sched_values, sched_len, sched_kind, control_base,
            inputs, aux, q, slope, sigma, q_left, q_right, flux, dudt, u1, face_top, face_bottom,
            b1, b2, diag, totals, ctx_top, ctx_bottom, bitlaw, nozzle, out):
    """Advance n_steps from step number step_index (t = t0 + k dt from the counter, not a sum);
    after every out_every-th step write (t, diag..., bstate...) into the next row of out.
    With follow_schedules the inputs follow the scenario's tables, else they are held.
    Before each step the sampled laws (the autodriller) take their samples due by its start from
    the outputs of the step before (their values at t; those at t = 0 Simulation takes from the
    steady state). Returns the number of rows written, or −1 − rows on a non-finite state."""
    rows = 0
    for k in range(n_steps):
        t = t0 + (step_index + k) * dt
        if follow_schedules:
            evaluate_inputs(t, bstate, sched_keys, sched_values, sched_len, sched_kind, control_base, inputs)
        sampled_laws(t, dt, bstate, diag, params, sched_keys, sched_values, sched_len)
        step(U, rho, bstate, inputs, dt, ports, bvel, element, element_params, cells, faces, params, aux, q,
             slope, sigma, q_left, q_right, flux, dudt, u1, face_top, face_bottom, b1, b2, diag, totals,
             ctx_top, ctx_bottom, bitlaw, nozzle)
        if not finite_step(diag, U, 0):
            return -1 - rows
        if (step_index + k + 1) % out_every == 0:
            write_row(out, rows, t0 + (step_index + k + 1) * dt, diag, bstate)
            rows += 1
    return rows


@jit_inline
def finite_step(diag, U, first_cell):
    """Whether the step left the outputs and the first cell's velocities finite."""
    return np.isfinite(diag[D_WOB] + diag[D_QREL] + diag[D_HOOK] + diag[D_BIT_SPEED] + U[V_I, first_cell]
                       + U[U_AX, first_cell])


@jit_inline
def write_row(out, row, t, diag, bstate):
    """out[row] = (t, diag..., bstate...): an output row (layout ROW_*)."""
    out[row, 0] = t
    for d in range(diag.shape[0]):
        out[row, 1 + d] = diag[d]
    for d in range(bstate.shape[0]):
        out[row, 1 + diag.shape[0] + d] = bstate[d]


@jit
def boundary_contexts(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right,
                      ctx_top, ctx_bottom):
    """The characteristic contexts of both string ends at the current state (what a
    co-simulation partner needs to solve its law against the string)."""
    reconstruct(U, rho, cells, faces, params, aux, q, slope, sigma, q_left, q_right)
    top_context(U, q_left, aux, cells, faces, ctx_top)
    bottom_context(U, q_right, aux, cells, faces, ctx_bottom)


@jit
def _end_context(U, rho, cells, faces, params, column, ctx, top, u, r, c, f, aux, q, slope, sigma, q_left,
                 q_right):
    """The context of one string end from its own cell alone: at both ends the reconstruction is
    first order (no limited slope), so the end cell fixes its face values. Works on copies (the
    one-cell arrays u … q_right): the solver's arrays, its density guesses included, stay
    untouched."""
    for k in range(U.shape[0]):
        u[k, 0] = U[k, column]
    r[0, 0] = rho[0, column]
    r[1, 0] = rho[1, column]
    for k in range(cells.shape[0]):
        c[k, 0] = cells[k, column]
    for k in range(faces.shape[0]):
        f[k, 0] = faces[k, column]
        f[k, 1] = faces[k, column + 1]
    reconstruct(u, r, c, f, params, aux, q, slope, sigma, q_left, q_right)
    if top:
        top_context(u, q_left, aux, c, f, ctx)
    else:
        bottom_context(u, q_right, aux, c, f, ctx)


@jit
def end_contexts(U, rho, cells, faces, params, ctx_top, ctx_bottom):
    """boundary_contexts' answer from the two end cells only (what a co-simulated string
    publishes after every step), without touching the solver's state. Both ends share one set of
    one-cell arrays (the reconstruction writes every entry it reads)."""
    n = U.shape[1]
    u = np.empty((U.shape[0], 1))
    r = np.empty((2, 1))
    c = np.empty((cells.shape[0], 1))
    f = np.empty((faces.shape[0], 2))
    aux = np.zeros((N_AUX, 1))
    q = np.zeros((N_RECON, 1))
    slope = np.zeros((N_RECON, 1))
    sigma = np.zeros((N_RECON, 1))
    q_left = np.zeros((N_RECON, 1))
    q_right = np.zeros((N_RECON, 1))
    _end_context(U, rho, cells, faces, params, 0, ctx_top, True, u, r, c, f, aux, q, slope, sigma, q_left,
                 q_right)
    _end_context(U, rho, cells, faces, params, n - 1, ctx_bottom, False, u, r, c, f, aux, q, slope, sigma,
                 q_left, q_right)
