"""Autodriller: a digital PI that sets the drawworks control torque (MODEL.md §12).

    e_k = y_set(t_k) − y_k                        sampled every Δt_c, held between samples
    ΔB_wg,k = −s (k_p e_k + k_i Σ_{j≤k} e_j Δt_c),  |ΔB_wg| ≤ ΔB_max,  |ΔB_wg,k − ΔB_wg,k−1| ≤ r_max Δt_c

ΔB_wg adds to the control torque B_wg of eq. 30. A lower brake torque lets the drum pay out line:
the string goes down, the WOB, the motor's torque and with it its pressure drop rise, and the
block moves faster. So a larger y needs a lower brake torque in every mode, s = +1:

    wob                     y = T_hook,off − T_e(0)      the rig's WOB estimate from the hook load
    differential_pressure   y = P_i(0) − P_i,off(0)      standpipe pressure above its off-bottom value
    rop                     y = u(0)                     the block (drum) speed, read as the block's
                                                         travel over the sample interval

T_hook,off and P_i,off(0) are the hook load and the standpipe pressure with the bit just off
bottom at the same pump rate (the steady state with G_b = 0, or given). Anti-windup: the sum is
not advanced while the output sits at a limit in the direction e pushes it.
"""

from drillsim.jit import jit

OFF, WOB, DIFFERENTIAL_PRESSURE, ROP = 0, 1, 2, 3
#: The scenario's autodriller.mode → the measured signal's code.
MODES = {"off": OFF, "wob": WOB, "differential_pressure": DIFFERENTIAL_PRESSURE, "rop": ROP}
#: The signal of each mode as results and FMUs name it, with its SI unit.
SIGNALS = {"wob": ("weight on bit estimated at the surface", "N"),
           "differential_pressure": ("motor differential pressure (standpipe above off bottom)", "Pa"),
           "rop": ("block speed (travel over the sample interval)", "m/s")}
#: The scenario's default gains (autodriller.<mode>_kp, _ki; N·m per unit of y, and per unit of
#: y·s). ΔB_wg moves the hook load by −ΔB_wg/r_w and, quasi-statically, the WOB by +ΔB_wg/r_w;
#: the motor's Δp follows the WOB at ≈ 64 Pa/N at the paper's point (the motor's k_p ×
#: dTOB/dWOB): wob 0.1 m, 0.1 m/s and differential_pressure 1.5e-3 m³, 1.5e-3 m³/s give the two
#: loops one crossover. The block speed answers a force through the bit's damping (≈ 2.1e6 N·s/m)
#: slowly, but through the drill pipe's axial impedance at the top (≈ 1.5e5 N·s/m) within a wave's
#: round trip: a gain matched to the first (2e5 N·s) makes the second loop oscillate at ≈ 1.6 s,
#: so the rop mode keeps 2e4 N·s, 5e4 N (docs/control.md: 1e5 N already makes a stable point
#: oscillate).


@jit
def measured_signal(mode, hook_load, standpipe_pressure, surface_velocity, off_bottom_reference):
    """y of the mode: the WOB estimate T_hook,off − T_e(0), the differential pressure
    P_i(0) − P_i,off(0), or the block speed u(0). `off_bottom_reference` is T_hook,off (wob) or
    P_i,off(0) (differential_pressure), unused for rop."""
    if mode == WOB:
        return off_bottom_reference - hook_load
    if mode == DIFFERENTIAL_PRESSURE:
        return standpipe_pressure - off_bottom_reference
    return surface_velocity


@jit
def pi_sample(error, integral, output_old, kp, ki, period, output_limit, rate_limit):
    """One sample of the PI: the new output ΔB_wg and the new error sum Σ e Δt_c (s = +1).
    The output is clipped to ±ΔB_max and to r_max Δt_c from the previous one; where a clip holds
    it against the way e drives it, the sum is not advanced (anti-windup)."""
    integral_new = integral + error * period
    raw = -(kp * error + ki * integral_new)
    out = min(max(raw, -output_limit), output_limit)
    step = rate_limit * period
    out = min(max(out, output_old - step), output_old + step)
    if (raw - out) * error < 0.0:   # clipped against the way −e pushes it: hold the sum
        integral_new = integral
    return out, integral_new
