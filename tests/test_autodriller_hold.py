"""Each autodriller mode holds its set point at a stable operating point after a formation step.

The paper's point is linearly unstable (docs/validation.md, docs/control.md); a stable point near
it, found with drillsim.modal (docs/control.md, "A stable point": every mode of periods 0.1–21 s
decays, worst −0.029 1/s at 0.565 s on 5 and 2.5 m grids): the
impedance top drive (which absorbs the pure torsion modes the rotary table reflects) and a motor
pressure slope k_p = 100 Pa/(N·m) instead of the ideal motor's 838 (which breaks the loop of the
1.5 s, 0.57 s and faster mud modes through the motor's pressure drop). There the rock softens
from 120 to 100 MPa at 1 s and the set point rises by 10 % at 5 s; each mode's mean error over
the last 10 s of a 60 s run is within 2 % of its set point (the issue's bound) and within a
stated margin of what was measured."""

import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.physics.autodriller import MODES, measured_signal
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.stability import stability_report
from drillsim.steady import steady_state

STABLE = ('top_drive.mode="impedance"', "pdm.pressure_slope=100.0",
          "formation.intrinsic_energy={time=[0, 1, 1], value=[120e6, 120e6, 100e6]}")
T_END = 60.0

# mode → (its own overrides, measured mean error over 50–60 s, the bound held)
CASES = {
    "wob": ((), 2e-6, 1e-4),
    # Δp follows the WOB through the motor's k_p: with k_p 8.4× below the ideal motor's, gains 8×
    # the defaults give the loop its usual crossover (the defaults settle too, in ≈ 90 s)
    "differential_pressure": (("autodriller.differential_pressure_kp=0.012",
                               "autodriller.differential_pressure_ki=0.012"), 1.9e-3, 5e-3),
    "rop": ((), 2.5e-3, 5e-3),
}


def test_the_operating_point_is_stable():
    """The premise: before the step and at the point each mode drives to (WOB 37 kN → 41 kN at
    100 MPa is the farthest of them), every mode in `drillsim stability`'s band decays."""
    for extra in ((), ("formation.intrinsic_energy=100e6", "bit.wob_initial=41e3")):
        report = stability_report(load_scenario("paper", overrides=STABLE[:2] + extra), n_modes=2)
        assert report["max_growth_rate_per_s"] < -0.01, report


def _signal(sim, out):
    """The mode's signal y at each row, as the autodriller reads it (the block speed as the
    travel over its sample interval)."""
    t, d, b = L.split_row(out.T)
    params = sim.model.params
    lag = int(round(params[L.P_AD_PERIOD] / (t[1] - t[0])))
    speed = d[L.D_SRP].copy()
    speed[lag:] = (b[L.B_BLOCK, lag:] - b[L.B_BLOCK, :-lag]) / (t[lag:] - t[:-lag])
    mode = int(params[L.P_AD_MODE])
    return t, np.array([measured_signal(mode, h, p, u, params[L.P_AD_REFERENCE])
                        for h, p, u in zip(d[L.D_HOOK], d[L.D_SPP], speed)])


@pytest.mark.parametrize("mode", list(CASES))
def test_each_mode_holds_its_set_point_after_a_formation_step(mode):
    extra, measured, bound = CASES[mode]
    ov = STABLE + extra + (f'autodriller.mode="{mode}"',)
    y0 = steady_state(load_scenario("paper", overrides=ov)).point["autodriller_signal"]
    y_set = 1.1 * y0
    sc = load_scenario("paper", overrides=ov + (f"autodriller.set_point={{time=[0, 5, 5], value=[{y0!r}, {y0!r}, "
                                                f"{y_set!r}]}}",))
    assert MODES[sc["autodriller"]["mode"]] != 0
    sim = Simulation(sc)
    out = np.vstack([sim.last_row[None, :], sim.advance(int(round(T_END / sim.dt)))])
    t, y = _signal(sim, out)
    late = t > T_END - 10.0
    error = (np.mean(y[late]) - y_set) / y_set
    assert abs(error) <= 0.02
    assert abs(error) <= bound, f"measured {error:.3g} (on record {measured:.2g})"
    assert np.mean(y[(t > 0.5) & (t < 1.0)]) == pytest.approx(y0, rel=1e-6)   # steady before the steps
