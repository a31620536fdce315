"""The sweep's figures, in drilling units: ROP against bit speed as WOB varies (the paper's
Fig. 8 from steady states) and maps of a metric over two varied keys. sweep.csv keeps the
scenario's SI values; only the figures convert them."""

from __future__ import annotations

import itertools
import math
import textwrap
from pathlib import Path

from drillsim.plotting import key_label, key_unit
from drillsim.sweep.spec import Sweep, cell_text

WOB = "bit.wob_initial"

#: (column, what it shows, its drilling unit, file) of the maps; the second only for transient
#: sweeps.
MAPS = (("rop_m_per_h_mean", "mean ROP (m/h)", "m/h", "map_rop_mean.png"),
        ("bit_rpm_ptp", "bit-speed oscillation, peak-to-peak (rpm)", "rpm", "map_bit_rpm_ptp.png"))

#: The map of the linear stability metric: its σ = 0 contour is drawn.
STABILITY_MAP = ("max_growth_rate", "largest growth rate σ (1/s)", "1/s", "map_max_growth_rate.png")

MAX_MAP_PANELS = 12


def value_text(key: str, text: str) -> str:
    """A grid value of key (its sweep.csv text, SI) in the key's drilling unit, without the unit."""
    _unit, factor = key_unit(key)
    try:
        return f"{float(text) * factor:.4g}"
    except ValueError:
        return text


def setting_text(key: str, text: str) -> str:
    """"key = value unit" of one grid value, for legends and panel titles."""
    unit, _factor = key_unit(key)
    shown = f"{key} = {value_text(key, text)}" + (f" {unit}" if unit else "")
    if key == "bit.wear_flat_width":
        shown += " (sharp)" if float(text) == 0.0 else " (blunt)"
    return shown


def _axis_order(sweep: Sweep, key: str) -> list[str]:
    """The grid values of key as text, sorted numerically when they are numbers."""
    texts = [cell_text(v) for v in sweep.vary[key]]
    try:
        return sorted(texts, key=float)
    except ValueError:
        return texts


def _groups(sweep: Sweep, exclude) -> tuple:
    """(the other varied keys, every combination of their values as text)."""
    others = [k for k in sweep.keys if k not in exclude and len(sweep.vary[k]) > 1]
    combos = list(itertools.product(*[[cell_text(v) for v in sweep.vary[k]] for k in others]))
    return others, combos


def _title(sweep: Sweep) -> str:
    return textwrap.shorten(f"{sweep.name}" + (f": {sweep.description}" if sweep.description else ""),
                            110, placeholder="…")


def _kind(sweep: Sweep) -> str:
    return "steady states" if sweep.steady_only else (
        f"last {sweep.metrics_window:g} s of {sweep.run_length:g} s runs from the steady state")


def plot_rop_against_bit_speed(sweep: Sweep, ok: list[dict], path, *, some_failed: bool) -> bool:
    """rop_vs_bit_rpm.png: mean ROP against mean bit speed, one curve (WOB increasing along it,
    its ends labelled in kN) per combination of the other varied keys. False when the sweep does
    not vary WOB or lacks those metrics."""
    if not (WOB in sweep.keys and len(sweep.vary[WOB]) > 1 and "rop_m_per_h" in sweep.metrics
            and "bit_rpm" in sweep.metrics):
        return False
    import matplotlib.pyplot as plt

    others, combos = _groups(sweep, [WOB])
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for combo in combos:
        sel = sorted((r for r in ok if all(r[k] == v for k, v in zip(others, combo))),
                     key=lambda r: float(r[WOB]))
        if not sel:
            continue
        label = ", ".join(setting_text(k, v) for k, v in zip(others, combo)) or None
        line, = ax.plot([r["bit_rpm_mean"] for r in sel], [r["rop_m_per_h_mean"] for r in sel],
                        "o-", ms=3.5, lw=1.2, label=label)
        for r in (sel[0], sel[-1]):
            ax.annotate(f"WOB {value_text(WOB, r[WOB])} kN", (r["bit_rpm_mean"], r["rop_m_per_h_mean"]),
                        textcoords="offset points", xytext=(4, 4), fontsize=7, color=line.get_color())
    ax.set_xlabel("mean bit speed (rpm)")
    ax.set_ylabel("mean ROP (m/h)")
    ax.set_title(f"{_title(sweep)}\nROP against bit speed as WOB varies ({_kind(sweep)}"
                 f"{'; failed runs left out' if some_failed else ''})", fontsize=9)
    ax.grid(alpha=0.3)
    if others:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _map_grids(ok, col, kx, ky, xs, ys, others, combos):
    """One (len(ys), len(xs)) array of `col` per combination of the other keys (NaN: no run)."""
    import numpy as np

    grids = []
    for combo in combos:
        z = np.full((len(ys), len(xs)), np.nan)
        for r in ok:
            if all(r[k] == v for k, v in zip(others, combo)) and r[kx] in xs and r[ky] in ys:
                z[ys.index(r[ky]), xs.index(r[kx])] = r[col]
        grids.append(z)
    return grids


def _colour_range(grids, unit) -> tuple:
    """(vmin, vmax) of the maps' one colour scale, spanning at least the unit's floor from the
    smallest value: a metric that only differs by round-off between runs is one colour."""
    import numpy as np

    from drillsim.plotting import span_floor

    vals = np.concatenate([g[np.isfinite(g)] for g in grids])
    if not vals.size:
        return 0.0, 1.0
    vmin, vmax = float(vals.min()), float(vals.max())
    return vmin, max(vmax, vmin + span_floor(vals, unit))


def _cell_format(vmin, vmax) -> str:
    """Cell values to the colour scale's resolution (a hundredth of its span), no finer."""
    span = vmax - vmin
    decimals = max(0, -math.floor(math.log10(span / 100.0))) if span > 0 else 0
    return f"{{:.{min(decimals, 6)}f}}"


def _map_panel(ax, z, kx, ky, xs, ys, vmin, vmax):
    import numpy as np

    cell = _cell_format(vmin, vmax)
    im = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, z,
                       vmin=vmin, vmax=vmax, cmap="viridis", shading="flat")
    if len(xs) <= 12 and len(ys) <= 12:
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                if np.isfinite(z[iy, ix]):
                    ax.text(ix, iy, cell.format(z[iy, ix]), ha="center", va="center",
                            fontsize=7, color="w" if z[iy, ix] < 0.5 * (vmin + vmax) else "k")
    step_x = max(1, math.ceil(len(xs) / 8))
    step_y = max(1, math.ceil(len(ys) / 12))
    ax.set_xticks(range(0, len(xs), step_x))
    ax.set_xticklabels([value_text(kx, v) for v in xs[::step_x]], fontsize=8,
                       rotation=30 if len(xs) > 4 else 0)
    ax.set_yticks(range(0, len(ys), step_y))
    ax.set_yticklabels([value_text(ky, v) for v in ys[::step_y]], fontsize=8)
    ax.set_xlabel(key_label(kx))
    ax.set_ylabel(key_label(ky))
    return im


def plot_map(sweep: Sweep, ok: list[dict], col: str, what: str, unit: str, path, *,
             some_failed: bool, contour_at=None) -> bool:
    """A map of metric `col` over the first two keys that take two or more values, one panel per
    combination of the other varied keys (at most MAX_MAP_PANELS), one colour scale, and the
    contour of `col` = contour_at where given (σ = 0: stable on one side, growing on the other).
    False when there is no such map to draw."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import ScalarFormatter

    axes_keys = [k for k in sweep.keys if len(sweep.vary[k]) > 1][:2]
    if len(axes_keys) != 2 or col not in ok[0]:
        return False
    kx, ky = axes_keys
    xs, ys = _axis_order(sweep, kx), _axis_order(sweep, ky)
    others, combos = _groups(sweep, axes_keys)
    if len(combos) > MAX_MAP_PANELS:
        return False
    grids = _map_grids(ok, col, kx, ky, xs, ys, others, combos)
    vmin, vmax = _colour_range(grids, unit)
    ncol = min(3, len(combos))
    nrow = math.ceil(len(combos) / ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(5.2 * ncol + 1, 4.2 * nrow + 0.6),
                            squeeze=False, layout="constrained")
    for i, (combo, z) in enumerate(zip(combos, grids)):
        ax = axs[i // ncol][i % ncol]
        im = _map_panel(ax, z, kx, ky, xs, ys, vmin, vmax)
        if contour_at is not None and np.nanmin(z) < contour_at < np.nanmax(z) and min(z.shape) >= 2:
            cs = ax.contour(np.arange(len(xs)), np.arange(len(ys)), z, levels=[contour_at],
                            colors="r", linewidths=1.5)
            ax.clabel(cs, fmt={contour_at: f"σ = {contour_at:g}"}, fontsize=8)
        if others:
            ax.set_title(", ".join(setting_text(k, v) for k, v in zip(others, combo)), fontsize=9)
    for j in range(len(combos), nrow * ncol):
        axs[j // ncol][j % ncol].axis("off")
    bar = fig.colorbar(im, ax=axs.ravel().tolist(), label=what)
    formatter = ScalarFormatter(useOffset=False)
    formatter.set_scientific(False)
    bar.formatter = formatter
    bar.update_ticks()
    fig.suptitle(f"{_title(sweep)}\n{what}: {_kind(sweep)}{'; blank: failed run' if some_failed else ''}",
                 fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_sweep(sweep: Sweep, rows: list[dict], out_dir) -> list[str]:
    """The sweep's figures (PNG, matplotlib Agg) in out_dir; returns their paths.

    - ``rop_vs_bit_rpm.png`` when bit.wob_initial is varied: mean ROP against mean bit speed,
      one curve (WOB increasing along it) per combination of the other varied keys — from steady
      states this is the paper's Fig. 8 (sharp and blunt cutters for bit.wear_flat_width).
    - ``map_rop_mean.png`` and, for transient sweeps, ``map_bit_rpm_ptp.png`` when at least two
      keys take two or more values: maps over the first two of them (one panel per combination
      of the other varied keys, at most 12); ``map_max_growth_rate.png`` likewise for a sweep of
      the stability metric, with its σ = 0 contour.

    Axes and legends give the scenario values in drilling units (kN, rpm, mm, MPa).
    """
    import matplotlib
    matplotlib.use("Agg")

    out = Path(out_dir)
    ok = [r for r in rows if not r.get("error")]
    if not ok:
        return []
    some_failed = len(ok) < len(rows)
    paths = []
    p = out / "rop_vs_bit_rpm.png"
    if plot_rop_against_bit_speed(sweep, ok, p, some_failed=some_failed):
        paths.append(str(p))
    for col, what, unit, fname in MAPS if not sweep.steady_only else MAPS[:1]:
        p = out / fname
        if plot_map(sweep, ok, col, what, unit, p, some_failed=some_failed):
            paths.append(str(p))
    col, what, unit, fname = STABILITY_MAP
    if col in sweep.metrics and plot_map(sweep, ok, col, what, unit, out / fname, some_failed=some_failed,
                                         contour_at=0.0):
        paths.append(str(out / fname))
    return paths
