"""The whole system in one loop: the steady state, then the compiled stepper in chunks.

`Simulation` is the one object that owns a running solver state; the monolithic CLI run, the
DrillingSystem FMU and the StringHydraulics FMU all drive it.
"""

import base64
import time

import numpy as np

from drillsim.results import row_from_output, RESULT_COLUMNS
from drillsim.solver import layout as L
from drillsim.solver.elements import NO_ELEMENT_PARAMS, element_torque, no_element
from drillsim.solver.ports import PortSlot, TopTorsionLaw, sampled_laws, scenario_ports
from drillsim.solver.stepper import Workspace, advance, end_contexts
from drillsim.steady import SteadyState, steady_state

N_OUT = L.N_ROW


def encode_float64(a):
    """An array's float64 buffer as base64 text (solver state in a JSON document)."""
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.float64).tobytes()).decode("ascii")


def decode_float64(text, shape):
    """encode_float64's text back into a new array of `shape`."""
    return np.frombuffer(base64.b64decode(text), dtype=np.float64).reshape(shape).copy()


class SolverDiverged(RuntimeError):
    """The state became non-finite."""


class Simulation:
    """A solver state started from the steady state of a scenario, advanced step by step.
    `element`: a port element at the string's top rotation (drillsim.port_elements: a
    declaration's `bind(...)`, or the declaration itself with its defaults), or None."""

    def __init__(self, sc, *, dt=None, steady: SteadyState | None = None, element=None):
        self.steady = steady if steady is not None else steady_state(sc, dt=dt)
        self.model = self.steady.model
        self.U = self.steady.U.copy()
        self.rho = self.steady.rho.copy()
        self.bstate = self.steady.bstate.copy()
        self.ws = Workspace(self.model.n_cells)
        self.ws.inputs[:] = self.steady.inputs
        self.ws.diag[:] = 0.0
        self.step_index = 0
        self.time_offset = np.zeros(1)  # the time of the shorter steps taken (advance_short)
        self.ports = scenario_ports(sc)   # the port laws closing the string's ends (solver.ports)
        self.element, self.element_params = no_element, NO_ELEMENT_PARAMS
        self.follow_schedules = True
        steady_element_torque = self._place_element(element) if element is not None else 0.0
        self.last_row = self._initial_row()
        if element is not None:
            _t, d, _b = L.split_row(self.last_row)
            d[L.D_TOP_ELEMENT_TORQUE] = steady_element_torque
            if self.ports[PortSlot.TOP_TORSION] == TopTorsionLaw.ROTARY_TABLE:
                d[L.D_TD_TORQUE] += steady_element_torque
        self._first_samples()

    @property
    def dt(self):
        return self.model.dt

    @property
    def time(self):
        return self.time_offset[0] + self.step_index * self.model.dt

    def _initial_row(self):
        p = self.steady.point
        out = np.zeros(N_OUT)
        _t, d, b = L.split_row(out)
        d[L.D_WOB] = p["wob_N"]
        d[L.D_TOB] = p["tob_Nm"]
        d[L.D_DOC] = p["depth_of_cut_m"]
        d[L.D_ROP] = p["rop_m_per_s"]
        d[L.D_QREL] = p["motor_flow_rel"]
        d[L.D_PDM_DP] = p["motor_dp_Pa"]
        d[L.D_NOZZLE_DP] = p["nozzle_dp_Pa"]
        d[L.D_STATOR] = p["stator_speed_rad_s"]
        d[L.D_HOOK] = p["hook_load_N"]
        d[L.D_SPP] = p["standpipe_pressure_Pa"]
        d[L.D_BHP] = p["bottomhole_pressure_Pa"]
        d[L.D_SURF_TORQUE] = p["surface_torque_Nm"]
        d[L.D_ON_BOTTOM] = 1.0 if p["wob_N"] > 0 else 0.0
        d[L.D_SRP] = p["rop_m_per_s"]
        d[L.D_BIT_SPEED] = p["bit_speed_rad_s"]
        d[L.D_MOTOR_TORQUE] = p["tob_Nm"]
        d[L.D_TOP_SPEED] = p["rotary_speed_rad_s"]
        d[L.D_TD_TORQUE] = p["surface_torque_Nm"]
        b[:] = self.bstate
        return out

    def _place_element(self, element):
        """Put a bound port element at the top rotation and balance it in the starting state: at
        the steady top speed its torque T_x joins the string's, so a top drive's integral term and
        motor torque start at T_s + T_x (a prescribed speed needs nothing). Returns T_x."""
        if not hasattr(element, "params") and hasattr(element, "bind"):
            element = element.bind()   # a declaration: its defaults
        if not (hasattr(element, "law") and hasattr(element, "params")):
            raise TypeError(f"element {element!r}: not a port element (drillsim.port_elements.PortElement or "
                            "its bind(...))")
        law, params = element.law, np.ascontiguousarray(element.params, dtype=np.float64)
        m = self.model
        ctx_top, ctx_bottom = self.ws.ctx_top, self.ws.ctx_bottom
        end_contexts(self.U, self.rho, m.cells, m.faces, m.params, ctx_top, ctx_bottom)
        omega = float(self.steady.point["rotary_speed_rad_s"])
        torque = element_torque(law, ctx_top[L.K_CT], ctx_top[L.K_ZT], m.dt, params, omega)
        if not np.isfinite(torque):
            raise ValueError(f"port element {element.name}: its torque at the steady top speed is {torque}")
        if self.ports[PortSlot.TOP_TORSION] == TopTorsionLaw.DRIVE:
            self.bstate[L.B_TD_INTEGRAL] += torque
            self.bstate[L.B_TD_TORQUE] += torque
        self.element, self.element_params = law, params
        return torque

    def _first_samples(self):
        """The sampled laws' samples at t = 0, from the steady state's outputs (the later ones the
        stepper takes before each step, from the outputs of the step before). A row holds the
        state a step left, before the next step's samples: the initial row, the state before them."""
        m = self.model
        _t, d, _b = L.split_row(self.last_row)
        sampled_laws(0.0, m.dt, self.bstate, d, m.params, m.sched_keys, m.sched_values, m.sched_len)

    def advance(self, n_steps, out_every=None, *, last_only=False):
        """Advance n_steps; returns the output rows (t, diag, bstate) written every out_every
        steps (default: the scenario's output interval). With last_only, no row is kept on the
        way (memory independent of n_steps) and the one row returned is the state after the
        last step, as in last_row."""
        m = self.model
        if last_only:
            every = self.step_index + n_steps + 1   # no step index reaches a multiple of it
            n_rows = 0
        else:
            every = m.out_every if out_every is None else out_every
            n_rows = (self.step_index + n_steps) // every - self.step_index // every
        out = np.zeros((max(n_rows, 1), N_OUT))
        ws = self.ws
        rows = advance(self.U, self.rho, self.bstate, self.time_offset[0], self.step_index, n_steps, m.dt, every,
                       self.ports, ws.bvel, self.element, self.element_params, self.follow_schedules, m.cells,
                       m.faces, m.params, m.sched_keys, m.sched_values, m.sched_len, m.sched_kind,
                       self.steady.control_base, ws.inputs, *ws.arrays(), out)
        if rows < 0:
            raise SolverDiverged(f"non-finite state near t = {self.time:.6g} s")
        self.step_index += n_steps
        if last_only:
            out[0, L.ROW_T] = self.time   # what the kernel writes into a row
            _t, d, b = L.split_row(out[0])
            d[:] = ws.diag
            b[:] = self.bstate
            self.last_row = out[0].copy()
            return out
        if rows:
            self.last_row = out[rows - 1].copy()
        return out[:rows]

    def advance_short(self, h):
        """One step of h, shorter than the solver step (0 < h < dt: within the Courant limit),
        e.g. the rest of a communication step that is not a whole number of solver steps. The
        step counter stays; the time moves on by h. Returns the row after it, as in last_row."""
        m = self.model
        if not 0.0 < h < m.dt:
            raise ValueError(f"short step {h!r} s: must be > 0 and shorter than the solver step {m.dt!r} s")
        out = np.zeros((1, N_OUT))
        ws = self.ws
        rows = advance(self.U, self.rho, self.bstate, self.time, 0, 1, h, 2, self.ports, ws.bvel, self.element,
                       self.element_params, self.follow_schedules, m.cells, m.faces, m.params, m.sched_keys,
                       m.sched_values, m.sched_len, m.sched_kind, self.steady.control_base, ws.inputs,
                       *ws.arrays(), out)
        if rows < 0:
            raise SolverDiverged(f"non-finite state near t = {self.time:.6g} s")
        self.time_offset[0] += h
        out[0, L.ROW_T] = self.time
        _t, d, b = L.split_row(out[0])
        d[:] = ws.diag
        b[:] = self.bstate
        self.last_row = out[0].copy()
        return out

    def fluid_mass(self):
        """Mass of mud in pipe and annulus Σ (m_i + m_o) Δs (kg)."""
        ds = self.model.cells[L.C_DS]
        return float(np.sum((self.U[L.M_I] + self.U[L.M_O]) * ds))

    @property
    def pumped_mass(self):
        """Net mass that crossed the surface into the well since the start (kg)."""
        return float(self.ws.totals[0])

    def _evolving(self):
        ws = self.ws
        return {"U": self.U, "rho": self.rho, "bstate": self.bstate, "inputs": ws.inputs,
                "totals": ws.totals, "bvel": ws.bvel, "diag": ws.diag, "last_row": self.last_row,
                "time_offset": self.time_offset}

    def get_state(self):
        """Everything that evolves, as JSON-able data (float64 buffers in base64): what an FMU
        saves for get/set/serialize state."""
        state = {k: encode_float64(a) for k, a in self._evolving().items()}
        state["step_index"] = self.step_index
        return state

    def set_state(self, state):
        for k, a in self._evolving().items():
            a[...] = decode_float64(state[k], a.shape)
        self.step_index = int(state["step_index"])

    def snapshot(self):
        """A copy of everything that evolves, for a rollback in this process (restore): plain
        array copies, several times cheaper than get_state's encoding."""
        return self.step_index, [a.copy() for a in self._evolving().values()]

    def restore(self, snap):
        step_index, arrays = snap
        for a, b in zip(self._evolving().values(), arrays):
            a[...] = b
        self.step_index = step_index


def run(sc, *, t_end=None, dt=None, on_rows=None, progress=None):
    """Run scenario sc from its steady state to t_end (default numerics.t_end).

    on_rows(rows) receives each chunk of results rows (RESULT_COLUMNS, drilling units) as it is
    made, so that a caller can stream them to disk; progress(t) is told the simulated time.
    Returns (simulation, summary dict).
    """
    t0 = time.perf_counter()
    sim = Simulation(sc, dt=dt)
    t_end = sc["numerics"]["t_end"] if t_end is None else t_end
    m = sim.model
    n_total = int(round(t_end / m.dt))
    chunk = max(m.out_every, int(round(0.5 / m.dt / m.out_every)) * m.out_every)
    if on_rows is not None:
        on_rows(np.array([row_from_output(sim.last_row)]))
    done = 0
    t_start = time.perf_counter()
    while done < n_total:
        k = min(chunk, n_total - done)
        out = sim.advance(k)
        done += k
        if on_rows is not None and len(out):
            on_rows(np.array([row_from_output(r) for r in out]))
        if progress is not None:
            progress(sim.time)
    wall = time.perf_counter() - t0
    summary = {
        "scenario": sc,
        "wall_time_s": wall,
        "wall_time_steady_s": t_start - t0,
        "cells": int(m.n_cells),
        "steps": int(done),
        "time_step_s": m.dt,
        "courant_limit_step_s": m.dt_max,
        "courant_number": m.dt * m.max_wave_speed / float(m.well.cell_length.min()),
        "t_end_s": sim.time,
        "steady_state": sim.steady.point,
        "columns": list(RESULT_COLUMNS),
    }
    return sim, summary
