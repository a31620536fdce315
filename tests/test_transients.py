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


def test_lift_off_and_contact_again():
    """The driller raises the brake torque by 30 kN·m for 2 s (the brake follows with its 2 s
    time constant): the hook takes more than the WOB, the bit lifts off (WOB = TOB = ROP = 0, the
    hole depth stays), rises more than a metre, falls back and strikes the bottom again (the
    hole deepens anew). Everything stays finite."""
    from drillsim.solver import layout as L

    sim, r = _rows("paper", 15.0, overrides=[
        "surface.control_torque_offset={time=[0, 1, 1, 3, 3], value=[0, 0, 30e3, 30e3, 0]}"])
    off = r["wob_kN"] == 0.0
    assert off.any(), "the bit never left the bottom"
    assert np.all(r["tob_kNm"][off] == 0.0) and np.all(r["rop_m_per_h"][off] == 0.0)
    first_off = int(np.argmax(off))
    hole_at_lift_off = r["bit_depth_m"][:first_off].max()
    assert hole_at_lift_off - r["bit_depth_m"][first_off:].min() > 1.0
    assert sim.bstate[L.B_HOLE_DEPTH] > hole_at_lift_off + 1e-5, "the bit never came back to bottom"


def test_motor_stalls_under_a_heavy_weight():
    """The brake is released by 60 kN·m: the WOB rises far past the motor's stall torque; the
    bit stops (stall) or is carried by the string, and nothing becomes non-finite. While the bit
    is held the motor pumps: B_m = Q̄ B_max + B_I ω_s/Ω_I (MODEL.md §5, eq. 24) at every sample,
    with B_I = ΔP_I V/2π and ΔP_I = ΔP_d − k_p B_m from the recorded motor pressure drop."""
    import math

    from drillsim.solver import layout as L

    sim = Simulation(load_scenario("paper", overrides=[
        "surface.control_torque_offset={time=[0, 1, 1], value=[0, 0, -60e3]}"]))
    out = np.array(sim.advance(int(round(6.0 / sim.dt))))
    assert np.all(np.isfinite(out))
    rows = np.array([row_from_output(o) for o in out])
    r = {c: rows[:, i] for i, c in enumerate(RESULT_COLUMNS)}
    # measured 223 kN (from 37); 200 kN leaves 10 % for how the impact rings
    assert r["wob_kN"].max() > 200.0
    assert r["bit_rpm"].min() <= r["stator_rpm"].min() + 1e-9 or r["bit_rpm"].min() == 0.0
    d = out[:, 1:1 + L.N_DIAG]
    p = sim.model.params
    stuck = (d[:, L.D_BIT_SPEED] == 0.0) & (d[:, L.D_ON_BOTTOM] > 0.0)
    assert stuck.sum() > 100  # measured 444 of 3600
    bm = d[stuck, L.D_MOTOR_TORQUE]
    stator = d[stuck, L.D_STATOR]
    idle_torque = (d[stuck, L.D_PDM_DP] - p[L.P_KP] * bm) * p[L.P_VDISP] / (2.0 * math.pi)
    pumping = idle_torque * stator / p[L.P_OMI]
    assert pumping.max() > 0.25 * p[L.P_BMAX]  # a real part of the torque (measured 0.47)
    # measured 4.4e-16 (round-off of the sum); 1e-14 is ~20x that
    assert np.max(np.abs((d[stuck, L.D_QREL] * p[L.P_BMAX] + pumping) / bm - 1.0)) < 1e-14


def test_pump_stop_keeps_the_state_finite():
    """The pump stops between 1 and 1.2 s: the standpipe pressure falls at once by the friction
    it no longer drives, while the compressed mud in the pipe keeps flowing through the motor
    for seconds (the mud's period is ≈ 6 s) and the system swings hard (stall, lift-off). The
    state stays finite through it."""
    sim, r = _rows("paper", 6.0, overrides=["surface.pump_rate={time=[0, 1, 1.2], value=[0.025, 0.025, 0.0]}"])
    t = r["time_s"]
    assert r["standpipe_pressure_MPa"][np.searchsorted(t, 1.5)] < 0.6 * r["standpipe_pressure_MPa"][0]
    assert r["motor_flow_rel"].min() < 0.5
