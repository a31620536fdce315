"""The growth rates `drillsim stability` predicts with a top drive (drillsim.stability, the coupled
lines' linearisation with modal.TopDrive at the string's top, h = 10 and 5 m extrapolated to
h → 0) against the growth the monolithic solver shows from the same steady state
(docs/control.md, "The three tops in the runs").

The run: the paper's point with the scenario's top drive, every cell's angular velocity kicked by
δω = 1e-4 rad/s (linear: the bit speed moves by ~1e-5 rad/s over the 15 s), 15 s, MUSCL,
Δs = 10 m. The fit: a matrix pencil (drillsim.modal.pencil) of the bit speed over 2–15 s; for each
predicted mode the strongest pole within 1 % of its period (the 0.580 s torsional mode, σ +0.02,
is 2 % from the 0.569 s one).

Measured (bit speed, 2–15 s):

| top | mode | `drillsim stability` σ | fitted σ | difference |
|---|---|---|---|---|
| impedance (defaults) | 1.507 s (dominant) | +0.2172 | +0.2168 | 0.2 % |
| impedance (defaults) | 0.567 s (max σ)    | +0.2560 | +0.2406 | 6.0 % |
| impedance (defaults) | 3.10 s             | −0.0091 | +0.0049 | 0.014 1/s |
| stiff PI, k_p = k_i = 10⁶ | 3.043 s (dominant) | +0.0995 | +0.1000 | 0.5 % |
| stiff PI, k_p = k_i = 10⁶ | 1.504 s            | +0.1998 | +0.1990 | 0.4 % |
| stiff PI, k_p = k_i = 10⁶ | 0.569 s (max σ)    | +0.2626 | +0.2483 | 5.4 % |

So every growing mode agrees within 10 %, the issue's tolerance; the 0.57 s mode, the fastest and
weakest in the bit speed (a quarter of the 1.5 s mode's amplitude), is the loosest. The impedance
drive's 3 s mode is within ±0.015 1/s of neutral in both (a 13 s window holds four of its
periods; its σ is not resolved better than that), against the prescribed top's +0.0997.
A linearisation that ignored the drive (the prescribed top's modes) fails here: its growing 3.04 s
mode has no pole in the impedance run.
"""

import math

import pytest

from drillsim.modal.pencil import matrix_pencil
from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.stability import stability_report
from drillsim.steady import steady_state

TWO_PI = 2.0 * math.pi
KICK = 1e-4            # rad/s on every cell's ω
T_END, FIT_FROM = 15.0, 2.0

TOPS = {
    "impedance": ("top_drive.mode=impedance",),
    "stiff_pi": ("top_drive.mode=pi", "top_drive.kp=1e6", "top_drive.ki=1e6"),
}
#: The period (s) of the mode that dominates the bit speed's early growth with each top.
DOMINANT = {"impedance": 1.507, "stiff_pi": 3.043}


def _kicked_run(sc, st):
    sim = Simulation(sc, steady=st)
    sim.U[L.OMEGA] += KICK
    out = sim.advance(int(round(T_END / sim.dt)))
    return out[:, 0], out[:, 1 + L.D_BIT_SPEED]


def _pole_near(poles, period):
    near = [(lam, a) for lam, a in poles if abs(TWO_PI / lam.imag / period - 1.0) < 0.01]
    assert near, f"no pole of the run within 1 % of {period:.3f} s"
    return max(near, key=lambda q: q[1])


@pytest.mark.parametrize("top", list(TOPS))
def test_the_runs_growth_is_the_linear_analysis_growth(top):
    sc = load_scenario("paper", overrides=TOPS[top])
    st = steady_state(sc)
    report = stability_report(sc, n_modes=6, steady=st)
    t, bit = _kicked_run(sc, st)
    assert abs(bit[-1] - bit[0]) < 0.01      # still linear: the kick is 1e-4 rad/s
    poles = matrix_pencil(t, bit, t0=FIT_FROM, t1=T_END, dt=0.05, order=30)

    growing = [m for m in report["modes"] if m["growth_rate_per_s"] > 0.05]
    assert len(growing) >= 2
    for mode in growing:
        lam, _amp = _pole_near(poles, mode["period_s"])
        print(f"{top}: {mode['period_s']:.3f} s predicted sigma {mode['growth_rate_per_s']:+.4f}, "
              f"run {TWO_PI / lam.imag:.3f} s sigma {lam.real:+.4f}")
        assert lam.real == pytest.approx(mode["growth_rate_per_s"], rel=0.10)
        assert TWO_PI / lam.imag == pytest.approx(mode["period_s"], rel=0.01)

    # the worst mode is what `drillsim stability` reports as max_growth_rate_per_s
    worst = report["modes"][0]
    assert worst["growth_rate_per_s"] == report["max_growth_rate_per_s"] > 0.0
    assert _pole_near(poles, worst["period_s"])[0].real == pytest.approx(report["max_growth_rate_per_s"], rel=0.10)

    # the mode that dominates the run's early growth is the one the fit is cleanest on
    dominant = max(poles, key=lambda q: q[1] if q[0].real > 0.05 else 0.0)[0]
    assert TWO_PI / dominant.imag == pytest.approx(DOMINANT[top], rel=0.01)

    if top == "impedance":
        # the 3 s pair: neutral in both (predicted −0.009 1/s, fitted +0.005), not +0.0997
        slow = [m for m in report["modes"] if abs(m["period_s"] / 3.1 - 1.0) < 0.05]
        assert slow and slow[0]["growth_rate_per_s"] < 0.0
        lam, _amp = _pole_near(poles, slow[0]["period_s"])
        assert abs(lam.real - slow[0]["growth_rate_per_s"]) < 0.02 and lam.real < 0.03
