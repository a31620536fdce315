"""What every figure shares: scenario values in the paper's drilling units (kN, kN·m, rpm,
m/h, MPa, mm, L/s) and y-ranges that never show round-off as signal.

A panel whose values hardly move (a run holding its steady state) would otherwise be scaled to
its round-off, labelled with an offset such as "1e−9+6.392083918e1" and filled with noise. Its
y-range is widened to at least :func:`span_floor` of its values, and ticks are written out plainly
(no offset, no multiplier)."""

from __future__ import annotations

import numpy as np

from drillsim.results import RPM

#: SI unit of a scenario key (as SCHEMA spells it) → (drilling unit, factor from SI).
DRILLING_UNITS = {
    "N": ("kN", 1e-3),
    "N*m": ("kN·m", 1e-3),
    "rad/s": ("rpm", RPM),
    "m^3/s": ("L/s", 1e3),
    "Pa": ("MPa", 1e-6),
    "N*m*s/rad": ("kN·m·s/rad", 1e-3),   # the top drive's gains: torque per speed, per angle
    "N*m/rad": ("kN·m/rad", 1e-3),
}

#: Keys shown in another unit than their SI unit's drilling one: cutter wear and diameters in
#: mm, mud yield stress and consistency as the rheology gives them.
KEY_UNITS = {
    "bit.wear_flat_width": ("mm", 1e3),
    "bit.diameter": ("mm", 1e3),
    "string.sections[].outer_diameter": ("mm", 1e3),
    "string.sections[].inner_diameter": ("mm", 1e3),
    "hole.sections[].diameter": ("mm", 1e3),
    "mud.yield_stress": ("Pa", 1.0),
}

#: Drilling unit → the smallest y-span a panel in that unit is drawn over.
UNIT_FLOORS = {
    "m/h": 1.0,
    "kN": 1.0,
    "kN·m": 0.1,
    "rpm": 2.0,
    "MPa": 0.1,
    "1": 0.01,
}

#: The smallest y-span as a fraction of the panel's largest |value|.
RELATIVE_FLOOR = 0.01


def key_unit(key: str) -> tuple[str, float]:
    """(drilling unit, factor from SI) of a dotted scenario key; ("", 1.0) when dimensionless
    or not a scenario key."""
    import re

    from drillsim.scenario import SCHEMA

    schema_key = re.sub(r"\.(\d+)(?=\.|$)", "[]", re.sub(r"\[\d+\]", "[]", key))
    if schema_key in KEY_UNITS:
        return KEY_UNITS[schema_key]
    f = SCHEMA.get(schema_key)
    if f is None or not f.unit or f.unit == "1":
        return "", 1.0
    return DRILLING_UNITS.get(f.unit, (f.unit, 1.0))


def key_label(key: str, name: str = "") -> str:
    """An axis label of a scenario key in its drilling unit: "WOB (kN)"; the key itself when
    no name is given."""
    unit, _factor = key_unit(key)
    text = name or key
    return f"{text} ({unit})" if unit else text


def span_floor(values, unit: str, minimum: float = 0.0) -> float:
    """The smallest y-span for `values` (drilling `unit`): RELATIVE_FLOOR of their largest
    magnitude, the unit's floor, or `minimum`, whichever is largest."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    scale = float(np.max(np.abs(finite))) if finite.size else 0.0
    return max(RELATIVE_FLOOR * scale, UNIT_FLOORS.get(unit, 0.0), minimum)


def floor_ylim(ax, values, floor: float, *, symmetric: bool = False) -> None:
    """Widen the y-range of `ax` to at least `floor` around `values` (centred on them, or on
    zero when symmetric: a difference); write its ticks without an offset or a multiplier (a
    difference's ticks each with its own exponent where it needs one)."""
    from matplotlib.ticker import FuncFormatter, ScalarFormatter

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size:
        if symmetric:
            half = max(float(np.max(np.abs(v))) * 1.05, 0.5 * floor)
            ax.set_ylim(-half, half)
        else:
            lo, hi = float(v.min()), float(v.max())
            if hi - lo < floor:
                mid = 0.5 * (lo + hi)
                ax.set_ylim(mid - 0.5 * floor, mid + 0.5 * floor)
    if symmetric:
        ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _pos: f"{y:.3g}"))
        return
    fmt = ScalarFormatter(useOffset=False)
    fmt.set_scientific(False)
    ax.yaxis.set_major_formatter(fmt)
