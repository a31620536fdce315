"""Tests of drillsim.well: grid construction, per-cell properties and minimum-curvature survey."""

import copy
import math

import numpy as np
import pytest

from drillsim.well import Well, build_well, interpolate_survey, minimum_curvature

DEG = math.pi / 180.0


def paper_scenario(stations=None, cell_length=10.0):
    """The paper's well as a plain dict (only the parts well.py reads)."""
    return {
        "string": {
            "sections": [
                {"name": "drill pipe", "length": 2000.0, "outer_diameter": 0.127, "inner_diameter": 0.107},
                {"name": "BHA", "length": 110.0, "outer_diameter": 0.165, "inner_diameter": 0.076},
            ]
        },
        "hole": {
            "sections": [
                {"name": "casing", "depth": 1600.0, "diameter": 0.225, "friction_factor": 0.27,
                 "cased": True, "wall_shear_modulus": 8e9},
                {"name": "open hole", "depth": 2110.0, "diameter": 0.2159, "friction_factor": 0.4,
                 "cased": False, "wall_shear_modulus": 8e9},
            ]
        },
        "trajectory": {
            "stations": stations if stations is not None else [[0.0, 0.0, 0.0], [2110.0, 0.0, 0.0]]
        },
        "numerics": {"cell_length": cell_length},
        "steel": {"density": 7850.0, "youngs_modulus": 2.1e11, "poisson_ratio": 0.3},
    }


J_STATIONS = [[0.0, 0.0, 0.0], [780.0, 0.0, 0.0], [1270.0, 32.0, 0.0], [2110.0, 32.0, 0.0]]

# 3-D: vertical, build + turn, further build + turn through north, then hold.
STATIONS_3D = [
    [0.0, 0.0, 0.0],
    [500.0, 0.0, 0.0],
    [900.0, 20.0, 45.0],
    [1300.0, 45.0, 120.0],
    [1700.0, 60.0, 350.0],
    [2000.0, 62.0, 10.0],
    [2110.0, 62.0, 10.0],
]


def reference_minimum_curvature(stations_deg):
    """Independent textbook minimum curvature with the spherical-trig dogleg formula."""
    out = [(0.0, 0.0, 0.0)]
    n = e = v = 0.0
    for (md1, i1, a1), (md2, i2, a2) in zip(stations_deg[:-1], stations_deg[1:]):
        i1, a1, i2, a2 = (x * DEG for x in (i1, a1, i2, a2))
        cb = math.cos(i2 - i1) - math.sin(i1) * math.sin(i2) * (1.0 - math.cos(a2 - a1))
        beta = math.acos(max(-1.0, min(1.0, cb)))
        rf = 1.0 if beta < 1e-12 else 2.0 / beta * math.tan(beta / 2.0)
        dmd = md2 - md1
        n += dmd / 2.0 * (math.sin(i1) * math.cos(a1) + math.sin(i2) * math.cos(a2)) * rf
        e += dmd / 2.0 * (math.sin(i1) * math.sin(a1) + math.sin(i2) * math.sin(a2)) * rf
        v += dmd / 2.0 * (math.cos(i1) + math.cos(i2)) * rf
        out.append((n, e, v))
    return np.array(out)


# ------------------------------------------------------------------------------------------
# vertical paper well
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def vertical():
    return build_well(paper_scenario())


def test_vertical_grid(vertical):
    w = vertical
    assert isinstance(w, Well)
    assert w.n_cells == 211
    assert w.bit_depth == 2110.0
    np.testing.assert_allclose(w.cell_length, 10.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w.face_md, np.arange(212) * 10.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w.md, np.arange(211) * 10.0 + 5.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(w.tvd, w.md)
    np.testing.assert_array_equal(w.face_tvd, w.face_md)
    np.testing.assert_array_equal(w.north, 0.0)
    np.testing.assert_array_equal(w.east, 0.0)
    np.testing.assert_array_equal(w.inclination, 0.0)
    np.testing.assert_array_equal(w.cos_inclination, 1.0)
    np.testing.assert_array_equal(w.face_cos_inclination, 1.0)
    np.testing.assert_array_equal(w.dinc_ds, 0.0)
    np.testing.assert_array_equal(w.dazi_ds, 0.0)


def test_vertical_interfaces(vertical):
    w = vertical
    assert w.joint_faces.dtype == np.int64 and w.shoe_faces.dtype == np.int64
    assert w.joint_faces.tolist() == [200]
    assert w.shoe_faces.tolist() == [160]
    assert w.face_md[w.joint_faces[0]] == 2000.0
    assert w.face_md[w.shoe_faces[0]] == 1600.0
    assert w.string_section.dtype == np.int64 and w.hole_section.dtype == np.int64
    assert (w.string_section[:200] == 0).all() and (w.string_section[200:] == 1).all()
    assert (w.hole_section[:160] == 0).all() and (w.hole_section[160:] == 1).all()
    assert w.face_index_at(2000.0) == 200
    assert w.face_index_at(1603.0) == 160
    assert w.cell_index_at(1995.0) == 199
    assert w.cell_index_at(2000.0) == 200
    assert w.cell_index_at(0.0) == 0
    assert w.cell_index_at(2110.0) == 210
    assert w.cell_index_at(5000.0) == 210


def test_vertical_section_properties(vertical):
    w = vertical
    dp, bha = slice(0, 200), slice(200, 211)
    cas, oh = slice(0, 160), slice(160, 211)
    q = math.pi / 4.0
    for sl, od, idi in ((dp, 0.127, 0.107), (bha, 0.165, 0.076)):
        np.testing.assert_array_equal(w.pipe_od[sl], od)
        np.testing.assert_array_equal(w.pipe_id[sl], idi)
        np.testing.assert_allclose(w.bore_area[sl], q * idi**2, rtol=1e-14)
        np.testing.assert_allclose(w.pipe_outer_area[sl], q * od**2, rtol=1e-14)
        np.testing.assert_allclose(w.steel_area[sl], q * (od**2 - idi**2), rtol=1e-12)
        np.testing.assert_allclose(w.polar_moment[sl], math.pi / 32.0 * (od**4 - idi**4), rtol=1e-12)
    # spot values (hand-computed)
    assert w.steel_area[0] == pytest.approx(3.6756e-3, rel=1e-4)
    assert w.polar_moment[0] == pytest.approx(1.2672e-5, rel=1e-4)
    for sl, d, mu, c in ((cas, 0.225, 0.27, 1.0), (oh, 0.2159, 0.4, 0.0)):
        np.testing.assert_array_equal(w.hole_diameter[sl], d)
        np.testing.assert_array_equal(w.friction_factor[sl], mu)
        np.testing.assert_array_equal(w.cased[sl], c)
    np.testing.assert_array_equal(w.wall_shear_modulus, 8e9)
    np.testing.assert_allclose(w.annulus_area[165], q * (0.2159**2 - 0.127**2), rtol=1e-12)
    np.testing.assert_allclose(w.annulus_area[205], q * (0.2159**2 - 0.165**2), rtol=1e-12)
    np.testing.assert_allclose(w.annulus_area[5], q * (0.225**2 - 0.127**2), rtol=1e-12)
    # sum checks
    np.testing.assert_allclose(w.bore_area + w.steel_area, w.pipe_outer_area, rtol=1e-14)
    np.testing.assert_allclose(w.annulus_area + w.pipe_outer_area, q * w.hole_diameter**2, rtol=1e-14)
    assert (w.annulus_area > 0).all() and (w.steel_area > 0).all()


def test_array_layout(vertical):
    w = vertical
    n = w.n_cells
    shapes = {
        "face_md": n + 1, "md": n, "cell_length": n, "face_tvd": n + 1, "tvd": n,
        "north": n + 1, "east": n + 1, "inclination": n, "face_inclination": n + 1,
        "cos_inclination": n, "face_cos_inclination": n + 1, "dinc_ds": n, "azimuth": n,
        "dazi_ds": n, "pipe_od": n, "pipe_id": n, "hole_diameter": n, "friction_factor": n,
        "cased": n, "wall_shear_modulus": n, "bore_area": n, "pipe_outer_area": n,
        "steel_area": n, "annulus_area": n, "polar_moment": n,
    }
    for name, size in shapes.items():
        a = getattr(w, name)
        assert a.shape == (size,), name
        assert a.dtype == np.float64, name
        assert a.flags.c_contiguous, name
        assert not a.flags.writeable, name
    for name in ("string_section", "hole_section"):
        a = getattr(w, name)
        assert a.shape == (n,) and a.dtype == np.int64 and a.flags.c_contiguous
    with pytest.raises(AttributeError, match="cannot assign to field 'n_cells'"):
        w.n_cells = 3  # frozen
    with pytest.raises(ValueError, match="assignment destination is read-only"):
        w.md[0] = 1.0  # read-only


# ------------------------------------------------------------------------------------------
# minimum curvature: closed form for the paper's J well
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def jwell():
    return build_well(paper_scenario(J_STATIONS))


def j_closed_form(md):
    """TVD and horizontal displacement of the J well (vertical to 780, build to 32° over 490 m)."""
    theta, S = 32.0 * DEG, 490.0
    R = S / theta
    if md <= 780.0:
        return md, 0.0, 0.0
    if md <= 1270.0:
        a = (md - 780.0) / R
        return 780.0 + R * math.sin(a), R * (1.0 - math.cos(a)), a
    hold = md - 1270.0
    return (780.0 + R * math.sin(theta) + hold * math.cos(theta),
            R * (1.0 - math.cos(theta)) + hold * math.sin(theta), theta)


def test_j_well_tvd_at_bit(jwell):
    tvd, hor, _ = j_closed_form(2110.0)
    assert abs(jwell.face_tvd[-1] - tvd) < 1e-9
    assert abs(jwell.north[-1] - hor) < 1e-9
    assert abs(jwell.east[-1]) < 1e-12
    _, north, east, tv = minimum_curvature(J_STATIONS)
    assert abs(tv[-1] - tvd) < 1e-9 and abs(north[-1] - hor) < 1e-9


def test_j_well_positions_everywhere(jwell):
    """Faces and centres lie exactly on the arc (not a quadrature of cos α)."""
    ref_f = np.array([j_closed_form(s) for s in jwell.face_md])
    ref_c = np.array([j_closed_form(s) for s in jwell.md])
    np.testing.assert_allclose(jwell.face_tvd, ref_f[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(jwell.north, ref_f[:, 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(jwell.face_inclination, ref_f[:, 2], rtol=0, atol=1e-13)
    np.testing.assert_allclose(jwell.tvd, ref_c[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(jwell.inclination, ref_c[:, 2], rtol=0, atol=1e-13)
    np.testing.assert_allclose(jwell.cos_inclination, np.cos(ref_c[:, 2]), rtol=0, atol=1e-14)


def test_j_well_inclination_and_build_rate(jwell):
    w = jwell
    i = w.cell_index_at(1025.0)  # mid-build cell, centre at 1025 m
    assert w.md[i] == 1025.0
    assert w.inclination[i] == pytest.approx(32.0 * DEG * (1025.0 - 780.0) / 490.0, abs=1e-14)
    build = (w.md > 780.0) & (w.md < 1270.0)
    assert build.sum() == 49
    np.testing.assert_allclose(w.dinc_ds[build], 32.0 * DEG / 490.0, rtol=1e-12)
    np.testing.assert_allclose(w.dinc_ds[~build], 0.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(w.dazi_ds, 0.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(w.azimuth, 0.0, rtol=0, atol=1e-15)
    assert w.face_inclination[w.face_index_at(780.0)] == 0.0
    assert w.face_inclination[w.face_index_at(1270.0)] == pytest.approx(32.0 * DEG, abs=1e-14)


# ------------------------------------------------------------------------------------------
# 3-D (turn + build) against an independent implementation
# ------------------------------------------------------------------------------------------


def test_3d_stations_against_reference():
    ref = reference_minimum_curvature(STATIONS_3D)
    md, north, east, tvd = minimum_curvature(STATIONS_3D)
    np.testing.assert_array_equal(md, [s[0] for s in STATIONS_3D])
    np.testing.assert_allclose(north, ref[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(east, ref[:, 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tvd, ref[:, 2], rtol=0, atol=1e-9)
    assert abs(east[-1]) > 100.0 and abs(north[-1]) > 100.0  # genuinely 3-D

    inc, azi, n2, e2, t2 = interpolate_survey(STATIONS_3D, md)
    np.testing.assert_allclose(np.column_stack([n2, e2, t2]), ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(inc, [s[1] * DEG for s in STATIONS_3D], atol=1e-12)
    # vertical stations report the azimuth carried on by the path below; others their own
    np.testing.assert_allclose(azi[:2], 45.0 * DEG, atol=1e-14)
    np.testing.assert_allclose(azi[2:], [s[2] * DEG for s in STATIONS_3D[2:]], atol=1e-12)

    w = build_well(paper_scenario(STATIONS_3D))
    for k, s in enumerate(STATIONS_3D):
        j = w.face_index_at(s[0])
        assert w.face_md[j] == s[0]
        assert abs(w.north[j] - ref[k, 0]) < 1e-9
        assert abs(w.east[j] - ref[k, 1]) < 1e-9
        assert abs(w.face_tvd[j] - ref[k, 2]) < 1e-9


def test_3d_interpolated_points_are_on_the_arcs():
    """Re-surveying with interpolated points as extra stations reproduces the same positions."""
    md_q = np.linspace(0.0, 2300.0, 461)  # includes extrapolation beyond the last station
    inc, azi, north, east, tvd = interpolate_survey(STATIONS_3D, md_q)
    dense = sorted({*md_q.tolist(), *[s[0] for s in STATIONS_3D]})
    inc_d, azi_d, *_ = interpolate_survey(STATIONS_3D, np.array(dense))
    dense_st = [[m, i / DEG, a / DEG] for m, i, a in zip(dense, inc_d, azi_d)]
    ref = reference_minimum_curvature(dense_st)
    idx = [dense.index(m) for m in md_q.tolist()]
    np.testing.assert_allclose(north, ref[idx, 0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(east, ref[idx, 1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(tvd, ref[idx, 2], rtol=0, atol=1e-8)


def test_3d_derivatives():
    w = build_well(paper_scenario(STATIONS_3D))
    # finite differences of the interpolated direction
    h = 1e-3
    ip, ap, *_ = interpolate_survey(STATIONS_3D, w.md + h)
    im, am, *_ = interpolate_survey(STATIONS_3D, w.md - h)
    dazi = np.angle(np.exp(1j * (ap - am))) / (2 * h)
    np.testing.assert_allclose(w.dinc_ds, (ip - im) / (2 * h), rtol=0, atol=1e-8)
    incl = w.inclination > 1e-3
    np.testing.assert_allclose(w.dazi_ds[incl], dazi[incl], rtol=0, atol=1e-7)
    # dogleg severity is constant per arc: α′² + sin²α ψ′² = (β/ΔMD)²
    ref_dls = np.zeros(w.n_cells)
    for (m1, i1, a1), (m2, i2, a2) in zip(STATIONS_3D[:-1], STATIONS_3D[1:]):
        i1, a1, i2, a2 = (x * DEG for x in (i1, a1, i2, a2))
        cb = math.cos(i2 - i1) - math.sin(i1) * math.sin(i2) * (1.0 - math.cos(a2 - a1))
        ref_dls[(w.md > m1) & (w.md < m2)] = math.acos(min(1.0, cb)) / (m2 - m1)
    dls = np.hypot(w.dinc_ds, np.sin(w.inclination) * w.dazi_ds)
    np.testing.assert_allclose(dls, ref_dls, rtol=1e-10, atol=1e-15)
    # vertical top: no azimuth rate, azimuth carried by the first arc (45°)
    top = w.md < 500.0
    np.testing.assert_array_equal(w.dazi_ds[top], 0.0)
    np.testing.assert_allclose(w.azimuth[top], 45.0 * DEG, atol=1e-14)
    assert ((w.azimuth >= 0.0) & (w.azimuth < 2 * math.pi)).all()


# ------------------------------------------------------------------------------------------
# grids
# ------------------------------------------------------------------------------------------


def test_non_dividing_cell_length():
    w = build_well(paper_scenario(J_STATIONS, cell_length=7.0))
    assert 1600.0 in w.face_md.tolist() and 2000.0 in w.face_md.tolist()
    assert w.face_md[0] == 0.0 and w.face_md[-1] == 2110.0
    assert (w.cell_length >= 0.5 * 7.0).all() and (w.cell_length <= 1.5 * 7.0).all()
    assert w.cell_length.sum() == pytest.approx(2110.0, abs=1e-9)
    assert (np.diff(w.face_md) > 0).all()
    assert w.n_cells == 229 + 57 + 16
    assert w.face_md[w.joint_faces].tolist() == [2000.0]
    assert w.face_md[w.shoe_faces].tolist() == [1600.0]
    # geometry is still exact on the arcs
    ref = np.array([j_closed_form(s)[0] for s in w.face_md])
    np.testing.assert_allclose(w.face_tvd, ref, rtol=0, atol=1e-9)


def test_coarse_cell_length_keeps_interfaces():
    w = build_well(paper_scenario(cell_length=1000.0))
    # segments 0-1600, 1600-2000, 2000-2110: 2, 1 and 1 cells
    np.testing.assert_allclose(w.face_md, [0.0, 800.0, 1600.0, 2000.0, 2110.0])
    assert w.joint_faces.tolist() == [3] and w.shoe_faces.tolist() == [2]


def test_string_shorter_than_hole():
    sc = paper_scenario(J_STATIONS)
    sc["string"]["sections"][0]["length"] = 1500.0  # bit at 1610 m in a 2110 m hole
    w = build_well(sc)
    assert w.bit_depth == 1610.0
    assert w.face_md[-1] == 1610.0 and w.n_cells == 161
    assert w.face_md[w.joint_faces].tolist() == [1500.0]
    assert w.face_md[w.shoe_faces].tolist() == [1600.0]
    assert w.face_tvd[-1] == pytest.approx(j_closed_form(1610.0)[0], abs=1e-9)

    sc2 = copy.deepcopy(sc)
    sc2["string"]["sections"][0]["length"] = 1000.0  # bit at 1110 m, inside the casing
    w2 = build_well(sc2)
    assert w2.face_md[-1] == 1110.0 and w2.n_cells == 111
    assert w2.shoe_faces.size == 0
    assert (w2.hole_section == 0).all() and (w2.cased == 1.0).all()


def test_string_longer_than_hole_rejected():
    sc = paper_scenario()
    sc["string"]["sections"][0]["length"] = 2500.0
    with pytest.raises(ValueError, match=r"string length 2610\.0 m exceeds the hole depth 2110\.0 m"):
        build_well(sc)


def test_survey_starting_below_surface_and_extrapolation():
    # first station at 100 m: straight above it in its direction; surface is the TVD origin
    sc = paper_scenario([[100.0, 0.0, 0.0], [780.0, 0.0, 0.0], [1270.0, 32.0, 0.0]])
    w = build_well(sc)
    ref = np.array([j_closed_form(s) for s in w.face_md])  # straight hold beyond 1270 m
    np.testing.assert_allclose(w.face_tvd, ref[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(w.north, ref[:, 1], rtol=0, atol=1e-9)
    assert w.face_tvd[0] == 0.0


def test_invalid_survey_rejected():
    with pytest.raises(ValueError, match="survey station MDs must be strictly increasing"):
        minimum_curvature([[0.0, 0.0, 0.0], [100.0, 1.0, 0.0], [100.0, 2.0, 0.0]])


def test_near_coincident_interfaces_merge():
    sc = paper_scenario()
    sc["hole"]["sections"][0]["depth"] = 2000.0 + 1e-8  # shoe at the joint up to round-off
    w = build_well(sc)
    assert w.n_cells == 211 and (w.cell_length > 9.0).all()
    assert w.joint_faces.tolist() == [200] and w.shoe_faces.tolist() == [200]
