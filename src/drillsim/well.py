"""Well geometry: the finite-volume grid along the drill string and everything it sees.

The string coordinate is the measured depth ``s`` from the surface (``s = 0``) to the bit
(``s = L``, the total string length), as in Tikhonov et al. (2019). The trajectory is given as a
survey of stations ``[MD m, inclination deg, azimuth deg]`` and is interpolated by the
**minimum-curvature** method: between two stations the borehole axis is a circular arc whose
unit tangent rotates uniformly (a great-circle "slerp") from the first station's direction to the
second's. Positions, inclination α, azimuth ψ and their arc-length derivatives α′, ψ′ are all
evaluated exactly on those arcs (closed forms, no numerical quadrature). Beyond the last station
the hole continues straight in the last station's direction (and, symmetrically, straight in the
first station's direction before the first one).

Coordinates: ``north``, ``east`` horizontal, ``tvd`` the true vertical depth ``y(s)``, positive
downwards. The unit tangent is ``t = (sin α cos ψ, sin α sin ψ, cos α)`` in (N, E, TVD).

This is Python-side set-up code (plain numpy), not a compiled hot loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Well", "build_well", "minimum_curvature", "interpolate_survey"]

# Doglegs below this angle [rad] are treated as straight (the arc formulas are 0/0 there; the
# straight-line limit is exact to O(β²) ≈ 1e-18 relative).
_STRAIGHT_DOGLEG = 1e-9
# Horizontal tangent component below which the direction counts as vertical (azimuth undefined).
_VERTICAL_EPS = 1e-14
# Break points closer than this [m] are merged into one face (avoids sliver cells when, e.g., a
# casing shoe coincides with a tool joint up to round-off).
_BREAK_MERGE_TOL = 1e-6


# --------------------------------------------------------------------------------------------
# Survey (minimum curvature)
# --------------------------------------------------------------------------------------------


def _as_stations(stations_deg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    st = np.asarray(stations_deg, dtype=np.float64)
    if st.ndim != 2 or st.shape[1] != 3 or st.shape[0] < 1:
        raise ValueError("survey stations must be an (m, 3) array of [MD, inclination, azimuth]")
    if not np.all(np.isfinite(st)):
        raise ValueError("survey stations must be finite")
    md = st[:, 0].copy()
    if np.any(np.diff(md) <= 0.0):
        raise ValueError("survey station MDs must be strictly increasing")
    return md, np.radians(st[:, 1]), np.radians(st[:, 2])


def _tangent(inc: np.ndarray, azi: np.ndarray) -> np.ndarray:
    """Unit tangents (..., 3) in (N, E, TVD)."""
    s = np.sin(inc)
    return np.stack([s * np.cos(azi), s * np.sin(azi), np.cos(inc)], axis=-1)


def _dogleg(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Angle between unit vectors, robust for small and near-π angles."""
    cross = np.linalg.norm(np.cross(t1, t2), axis=-1)
    dot = np.sum(t1 * t2, axis=-1)
    return np.arctan2(cross, dot)


def minimum_curvature(stations_deg):
    """Positions at the survey stations by the standard minimum-curvature method.

    ``stations_deg``: (m, 3) array-like of ``[MD m, inclination deg, azimuth deg]``.
    Returns ``(md, north, east, tvd)``, each (m,) float64, with the first station at the origin.
    Per interval: ``Δp = ΔMD/2 · RF · (t₁ + t₂)``, ratio factor ``RF = 2/β · tan(β/2)``
    (``RF → 1`` as the dogleg ``β → 0``).
    """
    md, inc, azi = _as_stations(stations_deg)
    pos = _station_positions(md, _tangent(inc, azi))
    return md, pos[:, 0].copy(), pos[:, 1].copy(), pos[:, 2].copy()


def _station_positions(md: np.ndarray, t: np.ndarray) -> np.ndarray:
    pos = np.zeros((md.size, 3))
    if md.size > 1:
        beta = _dogleg(t[:-1], t[1:])
        rf = np.ones_like(beta)
        big = beta > _STRAIGHT_DOGLEG
        rf[big] = 2.0 / beta[big] * np.tan(0.5 * beta[big])
        dp = (0.5 * np.diff(md) * rf)[:, None] * (t[:-1] + t[1:])
        pos[1:] = np.cumsum(dp, axis=0)
    return pos


def _survey_eval(stations_deg, md_query):
    """Tangent, d(tangent)/ds and position on the minimum-curvature path at ``md_query``.

    Also returns, per query point, the azimuth to use where the tangent is vertical (the azimuth
    carried by the path below it, i.e. the continuous extension along the arc).
    """
    md, inc, azi = _as_stations(stations_deg)
    q = np.asarray(md_query, dtype=np.float64)
    shape = q.shape
    q = q.ravel()
    t_st = _tangent(inc, azi)
    p_st = _station_positions(md, t_st)
    m = md.size

    tan = np.empty((q.size, 3))
    dtan = np.zeros((q.size, 3))
    pos = np.empty((q.size, 3))
    azi_vertical = np.empty(q.size)

    before = q < md[0]
    after = q >= md[-1]
    inside = ~(before | after)

    # Straight extrapolation outside the surveyed range.
    # Azimuth carried through vertical stretches: that of the first non-vertical station at or
    # below, else of the last one above, else the station's own (an all-vertical survey).
    carried = azi.copy()
    nonvert = np.nonzero(np.sin(inc) > _VERTICAL_EPS)[0]
    if nonvert.size:
        j = np.arange(m)
        nxt = np.searchsorted(nonvert, j, side="left")
        has_next = nxt < nonvert.size
        carried = np.where(has_next, azi[nonvert[np.minimum(nxt, nonvert.size - 1)]],
                           azi[nonvert[-1]])

    if np.any(before):
        tan[before] = t_st[0]
        pos[before] = p_st[0] + (q[before] - md[0])[:, None] * t_st[0]
        azi_vertical[before] = carried[0]
    if np.any(after):
        tan[after] = t_st[-1]
        pos[after] = p_st[-1] + (q[after] - md[-1])[:, None] * t_st[-1]
        azi_vertical[after] = carried[-1]

    if np.any(inside) and m > 1:
        qi = q[inside]
        k = np.clip(np.searchsorted(md, qi, side="right") - 1, 0, m - 2)
        t1, t2 = t_st[k], t_st[k + 1]
        dmd = md[k + 1] - md[k]
        ds = qi - md[k]
        f = ds / dmd
        beta = _dogleg(t1, t2)
        tn = np.empty((qi.size, 3))
        dt = np.zeros((qi.size, 3))
        dp = np.empty((qi.size, 3))

        arc = beta > _STRAIGHT_DOGLEG
        if np.any(arc):
            b, fa, L = beta[arc], f[arc], dmd[arc]
            sb = np.sin(b)
            a1, a2 = t1[arc], t2[arc]
            # slerp tangent and its arc-length derivative
            c1 = np.sin((1.0 - fa) * b) / sb
            c2 = np.sin(fa * b) / sb
            tn[arc] = c1[:, None] * a1 + c2[:, None] * a2
            k_rate = b / L  # curvature [rad/m]
            d1 = -k_rate * np.cos((1.0 - fa) * b) / sb
            d2 = k_rate * np.cos(fa * b) / sb
            dt[arc] = d1[:, None] * a1 + d2[:, None] * a2
            # exact integral of the slerp tangent
            g1 = (np.cos((1.0 - fa) * b) - np.cos(b)) / (b * sb)
            g2 = (1.0 - np.cos(fa * b)) / (b * sb)
            dp[arc] = (L * g1)[:, None] * a1 + (L * g2)[:, None] * a2
        straight = ~arc
        if np.any(straight):
            tn[straight] = t1[straight]
            dp[straight] = ds[straight][:, None] * t1[straight]
        tn /= np.linalg.norm(tn, axis=1)[:, None]

        # Where the tangent is vertical (a vertical station, or a vertical-vertical interval)
        # use the azimuth the path carries on below: a great circle leaving a vertical station
        # keeps the next station's azimuth.
        azv = carried[k + 1]
        tan[inside] = tn
        dtan[inside] = dt
        pos[inside] = p_st[k] + dp
        azi_vertical[inside] = azv

    return (tan.reshape(shape + (3,)), dtan.reshape(shape + (3,)), pos.reshape(shape + (3,)),
            azi_vertical.reshape(shape))


def _angles(tan, dtan, azi_vertical):
    """α, ψ (rad, ψ in [0, 2π)) and α′, ψ′ (rad/m) from the tangent and its derivative."""
    tn, te, tz = tan[..., 0], tan[..., 1], tan[..., 2]
    dn, de, dz = dtan[..., 0], dtan[..., 1], dtan[..., 2]
    h = np.hypot(tn, te)
    inc = np.arctan2(h, tz)
    vertical = h <= _VERTICAL_EPS
    azi = np.where(vertical, azi_vertical, np.arctan2(te, tn))
    azi = np.mod(azi, 2.0 * np.pi)
    azi = np.where(azi >= 2.0 * np.pi, 0.0, azi)
    h_safe = np.where(vertical, 1.0, h)
    dh = (tn * dn + te * de) / h_safe
    # α = atan2(h, t_z) on the unit sphere: α′ = t_z h′ − h t_z′
    dinc = np.where(vertical, np.sign(tz) * np.hypot(dn, de), tz * dh - h * dz)
    dazi = np.where(vertical, 0.0, (tn * de - te * dn) / h_safe**2)
    return inc, azi, dinc, dazi


def interpolate_survey(stations_deg, md_array):
    """Inclination, azimuth and position on the minimum-curvature arcs at ``md_array``.

    Returns ``(inclination_rad, azimuth_rad, north, east, tvd)``, each shaped like ``md_array``;
    azimuth in [0, 2π). Positions are relative to the first station. Outside the surveyed MD
    range the path is straight in the first/last station's direction. Where the tangent is
    vertical the azimuth is that of the first non-vertical station below (else the last one
    above), so ψ is continuous into the first build and constant through vertical stretches.
    """
    tan, dtan, pos, azv = _survey_eval(stations_deg, md_array)
    inc, azi, _, _ = _angles(tan, dtan, azv)
    return inc, azi, pos[..., 0].copy(), pos[..., 1].copy(), pos[..., 2].copy()


def _survey_with_derivatives(stations_deg, md_array):
    tan, dtan, pos, azv = _survey_eval(stations_deg, md_array)
    inc, azi, dinc, dazi = _angles(tan, dtan, azv)
    return inc, azi, dinc, dazi, pos


# --------------------------------------------------------------------------------------------
# The well / grid
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Well:
    """Finite-volume grid along the drill string, s = 0 (surface) … L (bit).

    All arrays are contiguous float64 (int64 where stated) and read-only. ``n = n_cells``.
    Symbols refer to Tikhonov et al. (2019) where the paper has one.
    """

    n_cells: int
    """Number of cells n."""
    bit_depth: float
    """Bit depth L [m] = total string length (measured depth of the bit)."""

    face_md: np.ndarray
    """(n+1,) measured depth s of the cell faces [m]; face_md[0] = 0, face_md[-1] = L."""
    md: np.ndarray
    """(n,) measured depth s of the cell centres [m]."""
    cell_length: np.ndarray
    """(n,) cell length Δs [m]."""

    face_tvd: np.ndarray
    """(n+1,) true vertical depth y(s) at the faces [m] (minimum curvature, exact on the arcs)."""
    tvd: np.ndarray
    """(n,) true vertical depth y(s) at the cell centres [m]."""
    north: np.ndarray
    """(n+1,) northing of the faces [m]."""
    east: np.ndarray
    """(n+1,) easting of the faces [m]."""

    inclination: np.ndarray
    """(n,) inclination α at the cell centres [rad] (0 = vertical down)."""
    face_inclination: np.ndarray
    """(n+1,) inclination α at the faces [rad]."""
    cos_inclination: np.ndarray
    """(n,) cos α at the cell centres (= dy/ds)."""
    face_cos_inclination: np.ndarray
    """(n+1,) cos α at the faces."""
    dinc_ds: np.ndarray
    """(n,) α′ = dα/ds at the cell centres [rad/m] (analytic on the arc; the build rate)."""
    azimuth: np.ndarray
    """(n,) azimuth ψ at the cell centres [rad], in [0, 2π)."""
    dazi_ds: np.ndarray
    """(n,) ψ′ = dψ/ds at the cell centres [rad/m] (analytic on the arc; 0 where vertical)."""

    pipe_od: np.ndarray
    """(n,) pipe outer diameter [m]."""
    pipe_id: np.ndarray
    """(n,) pipe inner (bore) diameter [m]."""
    hole_diameter: np.ndarray
    """(n,) hole (casing inner / open hole) diameter [m]."""
    friction_factor: np.ndarray
    """(n,) string–wall Coulomb friction factor μ [-]."""
    cased: np.ndarray
    """(n,) 1.0 in cased hole, 0.0 in open hole."""
    wall_shear_modulus: np.ndarray
    """(n,) shear modulus of the wall (casing / rock) [Pa]."""

    bore_area: np.ndarray
    """(n,) pipe bore flow area π/4·id² [m²]."""
    pipe_outer_area: np.ndarray
    """(n,) area enclosed by the pipe outer diameter π/4·od² [m²]."""
    steel_area: np.ndarray
    """(n,) steel cross-section A* = π/4·(od² − id²) [m²]."""
    annulus_area: np.ndarray
    """(n,) annulus flow area π/4·(hole² − od²) [m²]."""
    polar_moment: np.ndarray
    """(n,) polar moment of area I_p = π/32·(od⁴ − id⁴) [m⁴]."""

    string_section: np.ndarray
    """(n,) int64 index into sc["string"]["sections"] of each cell."""
    hole_section: np.ndarray
    """(n,) int64 index into sc["hole"]["sections"] of each cell."""
    joint_faces: np.ndarray
    """int64 face indices where the string section changes (tool joints / BHA top)."""
    shoe_faces: np.ndarray
    """int64 face indices where the hole section changes (casing shoe(s))."""

    def face_index_at(self, md: float) -> int:
        """Index of the face nearest to measured depth ``md``."""
        return int(np.argmin(np.abs(self.face_md - float(md))))

    def cell_index_at(self, md: float) -> int:
        """Index of the cell containing measured depth ``md`` (clipped to the grid; a point
        exactly on an interior face belongs to the cell below it)."""
        i = int(np.searchsorted(self.face_md, float(md), side="right")) - 1
        return min(max(i, 0), self.n_cells - 1)


def _break_points(string_ends: np.ndarray, hole_depths: np.ndarray, L: float) -> np.ndarray:
    """0, each string-section end (exact), each hole depth strictly inside (0, L) unless it lies
    within _BREAK_MERGE_TOL of a point already present, and L."""
    pts = [0.0, *string_ends.tolist()]
    for d in hole_depths.tolist():
        if 0.0 < d < L and min(abs(d - p) for p in pts) > _BREAK_MERGE_TOL:
            pts.append(d)
    return np.unique(np.asarray(pts, dtype=np.float64))


def _readonly(a, dtype=np.float64) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype).copy()
    a.setflags(write=False)
    return a


def build_well(sc) -> Well:
    """Build the grid and all geometry fields from a validated scenario dict.

    Reads ``sc["string"]["sections"]`` (surface → bit), ``sc["hole"]["sections"]`` (``depth`` =
    MD of the section bottom, increasing), ``sc["trajectory"]["stations"]`` and
    ``sc["numerics"]["cell_length"]``. If the first survey station is below MD 0, the hole above
    it is taken straight in its direction and the surface is the TVD origin.
    """
    ssec, hsec, s_end, h_depth, L, dx = _sections(sc)
    face_md = _face_grid(s_end, h_depth, L, dx)
    n = face_md.size - 1
    md = 0.5 * (face_md[:-1] + face_md[1:])
    cell_length = np.diff(face_md)
    inc_f, pos_f, inc_c, azi_c, dinc_c, dazi_c, pos_c = _trajectory(sc, face_md, md)

    # ---- sections per cell (by cell centre)
    string_section = np.searchsorted(s_end, md, side="right").astype(np.int64)
    string_section = np.minimum(string_section, len(ssec) - 1)
    hole_section = np.searchsorted(h_depth, md, side="right").astype(np.int64)
    hole_section = np.minimum(hole_section, len(hsec) - 1)

    def per_string(key):
        return np.array([float(s[key]) for s in ssec])[string_section]

    def per_hole(key, conv=float):
        return np.array([conv(h[key]) for h in hsec])[hole_section]

    od = per_string("outer_diameter")
    idi = per_string("inner_diameter")
    hole_d = per_hole("diameter")
    bore = 0.25 * np.pi * idi**2
    outer = 0.25 * np.pi * od**2

    f = _readonly
    return Well(
        n_cells=int(n),
        bit_depth=L,
        face_md=f(face_md),
        md=f(md),
        cell_length=f(cell_length),
        face_tvd=f(pos_f[:, 2]),
        tvd=f(pos_c[:, 2]),
        north=f(pos_f[:, 0]),
        east=f(pos_f[:, 1]),
        inclination=f(inc_c),
        face_inclination=f(inc_f),
        cos_inclination=f(np.cos(inc_c)),
        face_cos_inclination=f(np.cos(inc_f)),
        dinc_ds=f(dinc_c),
        azimuth=f(azi_c),
        dazi_ds=f(dazi_c),
        pipe_od=f(od),
        pipe_id=f(idi),
        hole_diameter=f(hole_d),
        friction_factor=f(per_hole("friction_factor")),
        cased=f(per_hole("cased", lambda v: 1.0 if bool(v) else 0.0)),
        wall_shear_modulus=f(per_hole("wall_shear_modulus")),
        bore_area=f(bore),
        pipe_outer_area=f(outer),
        steel_area=f(outer - bore),
        annulus_area=f(0.25 * np.pi * (hole_d**2 - od**2)),
        polar_moment=f(np.pi / 32.0 * (od**4 - idi**4)),
        string_section=f(string_section, np.int64),
        hole_section=f(hole_section, np.int64),
        joint_faces=f((np.nonzero(np.diff(string_section))[0] + 1).astype(np.int64), np.int64),
        shoe_faces=f((np.nonzero(np.diff(hole_section))[0] + 1).astype(np.int64), np.int64),
    )


def _sections(sc):
    """The string and hole sections, checked: (string sections, hole sections, string section
    ends (MD), hole section depths, string length L, cell length Δs)."""
    ssec = list(sc["string"]["sections"])
    hsec = list(sc["hole"]["sections"])
    if not ssec or not hsec:
        raise ValueError("string and hole need at least one section each")
    dx = float(sc["numerics"]["cell_length"])
    if not dx > 0.0:
        raise ValueError("numerics.cell_length must be positive")
    s_len = np.array([float(s["length"]) for s in ssec])
    if np.any(s_len <= 0.0):
        raise ValueError("string section lengths must be positive")
    s_end = np.cumsum(s_len)
    L = float(s_end[-1])
    s_end[-1] = L
    h_depth = np.array([float(h["depth"]) for h in hsec])
    if np.any(np.diff(h_depth) <= 0.0):
        raise ValueError("hole section depths must be strictly increasing")
    if L > h_depth[-1] + _BREAK_MERGE_TOL:
        raise ValueError(f"string length {L} m exceeds the hole depth {h_depth[-1]} m")
    return ssec, hsec, s_end, h_depth, L, dx


def _face_grid(s_end, h_depth, L, dx):
    """The faces' MD: every string joint and casing shoe on a face, the cells between two
    breaks of equal length as near dx as a whole number of them allows."""
    bp = _break_points(s_end, h_depth, L)
    pieces = []
    for a, b in zip(bp[:-1], bp[1:]):
        m = max(1, int(round((b - a) / dx)))
        pieces.append(np.linspace(a, b, m + 1)[:-1])
    return np.concatenate(pieces + [np.array([L])])


def _trajectory(sc, face_md, md):
    """Inclination and position at the faces, and inclination, azimuth, their derivatives and
    position at the centres, from the survey (minimum curvature), origin at MD 0."""
    stations = np.asarray(sc["trajectory"]["stations"], dtype=np.float64)
    if stations.ndim == 2 and stations.shape[0] >= 1 and stations[0, 0] > 0.0:
        stations = np.vstack([[0.0, stations[0, 1], stations[0, 2]], stations])
    md0 = float(stations[0, 0])
    inc_f, _, _, _, pos_f = _survey_with_derivatives(stations, face_md)
    inc_c, azi_c, dinc_c, dazi_c, pos_c = _survey_with_derivatives(stations, md)
    # origin at MD 0 (identical to the first station when it is at MD 0)
    if md0 != 0.0:
        _, _, _, _, p0 = _survey_with_derivatives(stations, np.array([0.0]))
        pos_f = pos_f - p0[0]
        pos_c = pos_c - p0[0]
    return inc_f, pos_f, inc_c, azi_c, dinc_c, dazi_c, pos_c
