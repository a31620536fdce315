"""The paper's transients that the model settles independently of the self-oscillation: the ROP
step at the hardening (Fig. 9) and the drawworks balance that fixes the mean WOB (Fig. 13)."""

import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.results import RESULT_COLUMNS, row_from_output
from drillsim.scenario import load_scenario
from drillsim.steady import steady_state


def _rows(name, t_end, overrides=()):
    sim = Simulation(load_scenario(name, overrides=overrides))
    out = sim.advance(int(round(t_end / sim.dt)))
    rows = np.array([row_from_output(r) for r in out])
    assert np.all(np.isfinite(rows))
    return sim, {c: rows[:, i] for i, c in enumerate(RESULT_COLUMNS)}


def test_fig9_rop_falls_to_two_thirds_at_the_hardening():
    """Eq. 40 at fixed WOB: ROP ∝ 1/e, so 120 → 180 MPa gives 2/3 of the initial ROP; the mean
    over 1–3 s after the step is within 3 %."""
    sim, r = _rows("fig9", 4.0)
    rop0 = sim.steady.point["rop_m_per_s"] * 3600.0
    window = (r["time_s"] >= 2.0) & (r["time_s"] <= 4.0)
    mean = r["rop_m_per_h"][window].mean()
    print(f"ROP before {rop0:.3f} m/h, 2–4 s mean {mean:.3f} m/h, expected {rop0 * 2 / 3:.3f}")
    assert abs(mean / (rop0 * 2.0 / 3.0) - 1.0) < 0.03


def _wob_for_brake(target_brake):
    """The steady WOB whose hook-load balance needs the given brake torque (secant on WOB)."""
    def brake(wob):
        return steady_state(load_scenario("paper", overrides=[f"bit.wob_initial={wob}"])).point["brake_torque_Nm"]
    w0, w1 = 37e3, 52e3
    b0, b1 = brake(w0), brake(w1)
    for _ in range(20):
        w2 = w1 + (target_brake - b1) * (w1 - w0) / (b1 - b0)
        w0, b0, w1, b1 = w1, b1, w2, brake(w2)
        if abs(b1 - target_brake) < 1e-6:
            break
    return w1


@pytest.mark.slow
def test_fig13_mean_wob_follows_the_drawworks_balance():
    """A 4.5 kN·m lower control torque: over the last 20 s of 60 the mean WOB equals, within
    3 %, the steady WOB of the lowered brake torque, whatever self-oscillation or stall occurs."""
    sim, r = _rows("fig13", 60.0)
    target = _wob_for_brake(sim.steady.point["brake_torque_Nm"] - 4500.0) / 1e3
    window = r["time_s"] >= 40.0
    mean = r["wob_kN"][window].mean()
    print(f"mean WOB 40–60 s {mean:.3f} kN, steady WOB at the lowered brake torque {target:.3f} kN; "
          f"mean ROP {r['rop_m_per_h'][window].mean():.2f} m/h, ROP peak-to-peak "
          f"{np.ptp(r['rop_m_per_h'][window]):.1f} m/h, bit rpm peak-to-peak {np.ptp(r['bit_rpm'][window]):.1f}")
    assert abs(mean / target - 1.0) < 0.03


def _log_decrement(t, x):
    """Mean logarithmic decrement per cycle of the hook load's axial line (band 0.4–1.2 Hz)
    over 1–8 s; negative when the oscillation grows."""
    from scipy.signal import butter, filtfilt, find_peaks

    sel = (t > 1.0) & (t < 8.0)
    y = x[sel] - x[sel].mean()
    b, a = butter(2, [0.4, 1.2], btype="band", fs=1.0 / (t[1] - t[0]))
    yf = filtfilt(b, a, y)
    peaks, _ = find_peaks(yf, distance=int(0.8 / (t[1] - t[0])))
    amps = yf[peaks]
    assert len(amps) >= 3
    return float(np.mean(np.log(amps[:-1] / amps[1:])))


def test_j_well_damps_the_axial_oscillation_more_than_the_vertical_well():
    """Coulomb friction along the J-well's build and tangent removes axial energy: its
    logarithmic decrement exceeds the vertical well's by at least 0.1 per cycle."""
    _s, vertical = _rows("fig9", 8.0)
    _s, j_well = _rows("fig12", 8.0)
    dv = _log_decrement(vertical["time_s"], vertical["hook_load_kN"])
    dj = _log_decrement(j_well["time_s"], j_well["hook_load_kN"])
    print(f"log decrement per cycle: vertical {dv:.3f}, J-well {dj:.3f}")
    assert dj > dv + 0.1
