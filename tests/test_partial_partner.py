"""A partner that offers only the physical variables: a drawworks written with pythonfmu alone
(no drillsim in it) that takes the string's top characteristic (invariant and impedance, not
their `_predicted` twins) and gives the block speed and the hook load only — no slope, no
invariant, no predictor-stage values. It still couples with the string, first order in the
communication step: the error against the monolithic fig13 halves with the step."""

import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from drillsim.cosim import coordinator as co  # noqa: E402
from drillsim.cosim.system import write_ssd  # noqa: E402
from drillsim.monolithic import Simulation  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402
from drillsim.solver import layout as L  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402
from cosim_helpers import build_foreign_fmu, swap_component  # noqa: E402

# Eqs. 28 and 30 of the paper as a user would write them: the drum by backward Euler against the
# string's characteristic T_e = C − Z u, the brake exactly, towards B_0 plus a step of the control.
FOREIGN_DRAWWORKS = textwrap.dedent('''
    import math

    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class PlainDrawworks(Fmi2Slave):
        """Drum and brake, exchanging physical variables only."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.drum_inertia = 600.0
            self.drum_radius = 0.325
            self.brake_time_constant = 2.0
            self.brake_base = 0.0
            self.control_step_time = 1.0
            self.control_step = 0.0
            self.initial_velocity = 0.0
            self.top_axial_invariant = 0.0
            self.top_axial_impedance = 1.0
            self.surface_velocity = 0.0
            self.hook_load = 0.0
            self._brake = None
            for name in ("drum_inertia", "drum_radius", "brake_time_constant", "brake_base", "control_step_time",
                         "control_step", "initial_velocity"):
                self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.tunable))
            for name in ("top_axial_invariant", "top_axial_impedance"):
                self.register_variable(Real(name, causality=Fmi2Causality.input))
            for name in ("surface_velocity", "hook_load"):
                self.register_variable(Real(name, causality=Fmi2Causality.output))

        def exit_initialization_mode(self):
            self.surface_velocity = self.initial_velocity
            self._brake = self.brake_base
            self.hook_load = self.top_axial_invariant - self.top_axial_impedance * self.surface_velocity

        def do_step(self, t, h):
            control = self.brake_base + (self.control_step if t >= self.control_step_time - 1e-9 else 0.0)
            m = self.drum_inertia / self.drum_radius ** 2
            c, z = self.top_axial_invariant, self.top_axial_impedance
            u = (m * self.surface_velocity / h + c - self._brake / self.drum_radius) / (m / h + z)
            self._brake = control + (self._brake - control) * math.exp(-h / self.brake_time_constant)
            self.surface_velocity = u
            self.hook_load = c - z * u
            return True
''')


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    out = tmp_path_factory.mktemp("partial")
    for name in ("StringHydraulics", "Pdm", "Bit"):
        build_fmu.build(name, out)
    build_foreign_fmu(out, "PlainDrawworks", FOREIGN_DRAWWORKS)
    point = Simulation(load_scenario("fig13")).steady.point
    return _swap_drawworks(out, {"brake_base": point["brake_torque_Nm"], "control_step": -4500.0,
                                 "initial_velocity": point["rop_m_per_s"]})


def _swap_drawworks(out, parameters):
    """The four-FMU SSD of fig13 with PlainDrawworks.fmu in the drawworks' place, wired by the
    physical variables alone."""
    path = write_ssd(out / "partial.ssd", scenario="fig13", fmu_folder=".")
    return swap_component(path, remove="drawworks", name="drawworks", source="PlainDrawworks.fmu",
                          parameters=parameters,
                          connections=(("string", "top_axial_invariant", "drawworks", "top_axial_invariant"),
                                       ("string", "top_axial_impedance", "drawworks", "top_axial_impedance"),
                                       ("drawworks", "surface_velocity", "string", "surface_velocity")))


T_END = 4.0


@pytest.fixture(scope="module")
def monolithic():
    sim = Simulation(load_scenario("fig13"))
    every = int(round(0.01 / sim.dt))
    rows = np.vstack([sim.last_row[None, :], sim.advance(int(round(T_END / sim.dt)), out_every=every)])
    t, d, _b = L.split_row(rows.T)
    return t, {"drawworks.hook_load": d[L.D_HOOK], "drawworks.surface_velocity": d[L.D_SRP],
               "bit.wob": d[L.D_WOB], "string.standpipe_pressure": d[L.D_SPP]}


def _run(system, h):
    recorded = []

    class Sink:
        def columns(self, names):
            self.names = names

        def write(self, chunk):
            recorded.extend(chunk)
    sink = Sink()
    summary = co.cosimulate(system, t_end=T_END, step=h, output_interval=0.01, on_outputs=sink)
    return summary, sink.names, np.array(recorded)


def _errors(monolithic, names, rec):
    """nRMS per output from the first communication point on (before it the plain drawworks'
    hook load is made from its inputs' start values: the master feeds them with the first step)."""
    t, want = monolithic
    assert np.allclose(rec[:, 0], t, rtol=0, atol=1e-9)
    return {k: float(np.sqrt(np.mean((rec[1:, names.index(k)] - v[1:]) ** 2)) / np.ptp(v)) for k, v in want.items()}


def test_a_partner_with_physical_variables_only_couples_first_order(system, monolithic):
    """fig13 (the brake's control torque −4.5 kN·m at 1 s) with the plain drawworks, over 4 s,
    at the solver step Δt and at 2Δt: the string holds the partner's block speed over the
    step (no slope to re-solve it against its waves) and takes it for both of its stages (no
    predictor-stage value), so the coupling is first order. Measured: nRMS ≤ 3.6e-3 at Δt (block
    speed; hook load 6.1e-4, WOB 2.7e-3, standpipe pressure 1.7e-3) — the Drawworks FMU with its
    slopes and twins gives 1.6e-7 over fig13 — and the errors at 2Δt 1.79–2.09× those at Δt;
    held to < 1 % at Δt and each ratio in [1.6, 2.5] (first order: 2)."""
    dt = 1.0 / 600.0
    summary, names, fine = _run(system, dt)
    assert summary["instances"]["drawworks"] == "PlainDrawworks"
    _s, names2, coarse = _run(system, 2 * dt)
    e1 = _errors(monolithic, names, fine)
    e2 = _errors(monolithic, names2, coarse)
    assert max(e1.values()) < 0.01, e1
    for k in e1:
        assert 1.6 < e2[k] / e1[k] < 2.5, (k, e1, e2)
