"""Is an operating point stable, and which mode grows: the least damped modes of the coupled
lines' linearisation (drillsim.modal.coupled_line_stability) about a scenario's steady state,
with the scenario's top drive at the string's top, and what moves in each mode (its energy by
part of the system), as `drillsim stability` reports them. No time stepping: a point costs one
steady state and two sparse eigen-sweeps."""

from __future__ import annotations

import math

#: The band searched: periods from 2π/0.5 ≈ 12.6 s down to 2π/12 ≈ 0.52 s (the first torsional,
#: mud and axial modes of the paper's string; docs/validation.md).
OMEGA_RANGE = (0.5, 12.0)
#: The grids (m) extrapolated to h → 0 (second order).
GRIDS = (10.0, 5.0)


def top_torsion(sc, steady):
    """The string's top torsion port in the linearisation: the rotary table's prescribed speed
    ("fixed"), or the scenario's top drive (`[top_drive]`, mode pi or impedance) as a
    modal.TopDrive, its impedance tuning against Z_t = I_p √(ρ G) of the top cell."""
    from drillsim.modal.line_system import TopDrive
    from drillsim.solver import layout as L

    td = sc["top_drive"]   # the schema fills every key
    if td["mode"] == "prescribed":
        return "fixed"
    z_t = float(steady.model.cells[L.C_ZT, 0]) * float(td["impedance_scale"])
    return TopDrive(inertia=float(td["inertia"]), kp=float(td["kp"]), ki=float(td["ki"]),
                    torque_lag=float(td["torque_lag"]),
                    impedance=z_t if td["mode"] == "impedance" else None,
                    filter_time=1.0 / (2.0 * math.pi * float(td["filter_corner_frequency"])))


def stability_report(sc, *, n_modes=5, steady=None) -> dict:
    """{"scenario", "modes": [{"period_s", "growth_rate_per_s", "energy_shares": {...}}],
    "max_growth_rate_per_s"} for the validated scenario sc: its n_modes least damped modes in the
    band, the largest growth rate first. Energy shares: torsion, axial, pipe_mud, annulus_mud,
    rotor (they sum to 1)."""
    from drillsim.modal import coupled_line_stability
    from drillsim.steady import steady_state

    if not (isinstance(n_modes, int) and n_modes >= 1):
        raise ValueError(f"n_modes = {n_modes!r}: a whole number ≥ 1")
    st = steady if steady is not None else steady_state(sc)
    result = coupled_line_stability(st, omega_range=OMEGA_RANGE, hs=GRIDS, top_torsion=top_torsion(sc, st))
    m = result.modes
    order = sorted(range(len(m.eigenvalues)), key=lambda i: -m.eigenvalues[i].real)
    modes = [{"period_s": float(2.0 * math.pi / m.eigenvalues[i].imag),
              "growth_rate_per_s": float(m.eigenvalues[i].real),
              "energy_shares": {name: float(v) for name, v in zip(m.SHARES, m.shares[i])}}
             for i in order[:n_modes]]
    return {"scenario": sc["meta"]["name"], "modes": modes,
            "max_growth_rate_per_s": modes[0]["growth_rate_per_s"] if modes else math.nan}


def verdict(report) -> str:
    """One line: stable or unstable, the worst mode, what moves in it, its e-folding time."""
    if not report["modes"]:
        return f"{report['scenario']}: no mode found in the band searched"
    worst = report["modes"][0]
    sigma, period = worst["growth_rate_per_s"], worst["period_s"]
    shares = sorted(worst["energy_shares"].items(), key=lambda kv: -kv[1])
    what = ", ".join(f"{name.replace('_', ' ')} {share:.0%}" for name, share in shares[:2] if share >= 0.05)
    if sigma > 0.0:
        return (f"{report['scenario']}: unstable — the {period:.3g} s mode ({what}) grows at "
                f"σ = {sigma:+.4f} 1/s (amplitude ×e in {1.0 / sigma:.3g} s)")
    return (f"{report['scenario']}: stable — the least damped mode, {period:.3g} s ({what}), decays at "
            f"σ = {sigma:+.4f} 1/s")
