"""Robustness: property-based tests of the scenario loader and the subsystem laws, corrupt
scenario files through the command line, and a short long-run memory check.

What was tried and found is in docs/robustness.md. Hypothesis example counts are kept modest
(settings below) so that the file, the marked-slow long run apart, takes well under a minute.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from drillsim.physics import bit, drawworks, friction, nozzle, pdm, rheology
from drillsim.scenario import SCHEMA, ScenarioError, load_scenario, scenario_value
from drillsim.steady import SteadyStateError, steady_state

ROOT = Path(__file__).resolve().parents[1]
DRILLSIM = str(Path(sys.executable).parent / "drillsim")
FAST = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
PAPER = load_scenario("paper")

finite = dict(allow_nan=False, allow_infinity=False)


def _problems(err):
    return list(err.problems or [str(err)])


# ============================================================================ scenario loader

# Keys perturbed around the paper's values by a factor 10^U(-½, ½): a random but physical
# drilling case (the string, mud, motor, bit, drawworks and surface controls).
PERTURBED = (
    "mud.density", "mud.sound_speed", "mud.yield_stress", "mud.consistency", "mud.flow_index",
    "steel.youngs_modulus", "pdm.rated_flow", "pdm.idle_speed", "pdm.stall_torque",
    "pdm.nonlinearity", "pdm.rotor_inertia", "pdm.drag_coefficient", "bit.nozzle_area",
    "bit.wob_initial", "bit.cutting_ratio", "bit.contact_slope", "bit.wear_friction",
    "formation.intrinsic_energy", "drawworks.drum_inertia", "drawworks.drum_radius",
    "drawworks.brake_time_constant", "surface.pump_rate", "surface.rotary_speed",
    "string.sections.0.length", "string.sections.1.length", "hole.sections.0.friction_factor",
    "hole.sections.1.friction_factor",
)


def _assert_finite_steady(st_):
    numbers = {k: v for k, v in st_.point.items() if not isinstance(v, str)}
    bad = [k for k, v in numbers.items() if not math.isfinite(float(v))]
    assert not bad, f"non-finite steady-state values: {bad}"
    assert np.all(np.isfinite(st_.U)) and np.all(np.isfinite(st_.bstate))
    assert st_.point["regime"] in ("running", "stalled")


# the forms a SteadyStateError takes (steady.py)
_STEADY_SAYS = (r"no steady circulation: in the (pipe|annulus) at |no steady state for these values: \w+|"
                r"no finite steady state for these values: \w+ not finite|steady state did not converge in \d+ iterations|"
                r"bit\.wob_initial = \S+ N: more than the string can put on the bit")


@settings(max_examples=25, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(factors=st.dictionaries(st.sampled_from(PERTURBED), st.floats(-0.5, 0.5), min_size=1, max_size=8),
       wear=st.sampled_from([0.0, 0.0, 1e-3, 5e-3]),
       incl=st.sampled_from([None, 10.0, 45.0]))
def test_random_valid_scenario_gives_finite_steady_state_or_project_error(factors, wear, incl):
    """A random physical scenario loads, and its steady state is finite — or the project's own
    ScenarioError / SteadyStateError says why not. Never another exception."""
    ov = {k: float(scenario_value(PAPER, k)) * 10.0 ** f for k, f in factors.items()}
    ov["bit.wear_flat_width"] = wear
    total = 2000.0 * 10 ** factors.get("string.sections.0.length", 0.0) + \
        110.0 * 10 ** factors.get("string.sections.1.length", 0.0)
    ov["hole.sections.1.depth"] = max(total, 1600.0 * 1.01)  # bit on bottom, hole below the shoe
    if incl is not None:
        ov["trajectory.stations"] = [[0.0, 0.0, 0.0], [500.0, incl, 0.0]]
    try:
        sc = load_scenario("paper", overrides=ov)
    except ScenarioError as err:
        # each problem names one of the keys set (none has been seen: the ranges are physical)
        for line in _problems(err):
            assert any(_shown(k) in line for k in ov), (line, ov)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            st_ = steady_state(sc)
        except SteadyStateError as err:
            assert re.match(_STEADY_SAYS, str(err)), str(err)
            return
    _assert_finite_steady(st_)


# Extreme values that pass the schema (no upper bounds there) — each must give a finite steady
# state or the project's error. Those marked failed when written (docs/robustness.md, bugs S1–S4).
# The last entry is what each gives now: None a finite steady state, else what its
# SteadyStateError says (a regular expression).
_KNOWN = "non-project exception or non-finite steady state (docs/robustness.md)"
_PIPE = r"no steady circulation: in the pipe at .* m the mud density falls to .*: the pump cannot drive it"
_ANNULUS = _PIPE.replace("pipe", "annulus")
EXTREMES = [
    ("surface.pump_rate", 2.5, None, _PIPE),
    ("surface.pump_rate", 25.0, None, _PIPE),
    ("mud.yield_stress", 8e5, None, _ANNULUS),
    ("mud.consistency", 3e5, None, _PIPE),
    ("steel.youngs_modulus", 2.1e5, None, _ANNULUS),
    ("bit.wob_initial", 3.7e10, None, _PIPE),
    ("mud.density", 1.377e-3, None, _PIPE),
    ("bit.nozzle_area", 5e-7, None, _PIPE),
    ("pdm.rated_flow", 2.5e-8, None, _PIPE),
    ("mud.sound_speed", 1e300, None, r"no steady state for these values: OverflowError"),
    ("mud.reference_pressure", 3e9, None, r"no steady state for these values: ValueError: math domain error"),
    ("steel.density", 1e-300, None, r"no steady state for these values: ZeroDivisionError"),
    ("numerics.cell_length", 1e-300, None, r"no steady state for these values: ValueError: Maximum allowed size"),
    ("steel.density", 1e300, None, None),
    ("pdm.idle_speed", 1e-300, None, None),
    ("surface.rotary_speed", 1e300, None, r"no finite steady state for these values: bottomhole_pressure_Pa not finite"),
]


@pytest.mark.parametrize("key,value,says", [
    pytest.param(k, v, says, id=f"{k}={v:g}",
                 marks=[pytest.mark.xfail(reason=f"{why}; {_KNOWN}", strict=False)] if why else [])
    for k, v, why, says in EXTREMES])
def test_extreme_valid_value_gives_finite_steady_state_or_project_error(key, value, says):
    sc = load_scenario("paper", overrides={key: value})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if says is None:
            _assert_finite_steady(steady_state(sc))
        else:
            with pytest.raises(SteadyStateError, match=says):
                steady_state(sc)


def _shown(key):
    """How the loader names a key in its messages: list items as [i]."""
    parts = key.split(".")
    out = parts[0]
    for p in parts[1:]:
        out += f"[{p}]" if p.isdigit() else f".{p}"
    return out


FLOAT_KEYS = sorted([k for k, f in SCHEMA.items() if f.kind in ("float", "time_schedule", "time_or_depth_schedule")
                     and "[]" not in k] + [
    "string.sections.0.length", "string.sections.1.outer_diameter", "string.sections.1.inner_diameter",
    "hole.sections.0.depth", "hole.sections.1.diameter", "hole.sections.0.friction_factor",
    "hole.sections.1.wall_shear_modulus"])


def _field(key):
    """The schema field of a dotted key; list items (string.sections.0.length) by their [] key."""
    parts = key.split(".")
    if len(parts) == 4 and parts[2].isdigit():
        return SCHEMA[f"{parts[0]}.{parts[1]}[].{parts[3]}"]
    return SCHEMA[key]


def _out_of_range(f, draw):
    """A number outside the field's range, or None when the field is unbounded."""
    cands = []
    if f.exclusive_minimum is not None:
        cands += [f.exclusive_minimum, f.exclusive_minimum - draw(st.floats(1e-9, 1e9, **finite))]
    if f.minimum is not None:
        cands.append(f.minimum - draw(st.floats(1e-9, 1e9, **finite)))
    if f.maximum is not None:
        cands.append(f.maximum + draw(st.floats(1e-9, 1e9, **finite)))
    if f.exclusive_maximum is not None:
        cands += [f.exclusive_maximum, f.exclusive_maximum + draw(st.floats(1e-9, 1e9, **finite))]
    return draw(st.sampled_from(cands)) if cands else None


@st.composite
def bad_value(draw, key):
    f = _field(key)
    kinds = ["nan", "inf", "-inf", "bool", "string", "list", "table"]
    if _out_of_range(f, draw) is not None:
        kinds += ["range"] * 3
    kind = draw(st.sampled_from(kinds))
    return {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "bool": draw(st.booleans()),
            "string": draw(st.text(max_size=6)), "list": [1.0, 2.0], "table": {"x": 1.0},
            "range": _out_of_range(f, draw) if kind == "range" else None}[kind]


@FAST
@given(data=st.data())
def test_invalid_value_is_refused_with_the_key_named(data):
    key = data.draw(st.sampled_from(FLOAT_KEYS))
    value = data.draw(bad_value(key))
    f = _field(key)
    if f.kind in ("time_schedule", "time_or_depth_schedule") and isinstance(value, list):
        value = {"x": 1.0}  # a list is no schedule either; keep the message about the key
    as_text = data.draw(st.booleans()) and not isinstance(value, (dict, list, str))
    text = {True: "true", False: "false"}.get(value, repr(value)) if isinstance(value, bool) else repr(value)
    overrides = [f"{key}={text}"] if as_text else {key: value}
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper", overrides=overrides)
    shown = _shown(key)
    assert any(shown in p for p in _problems(err.value)), (shown, _problems(err.value))


@FAST
@given(values=st.dictionaries(st.sampled_from(FLOAT_KEYS), st.floats(allow_nan=True, allow_infinity=True),
                              min_size=1, max_size=5))
def test_any_float_overrides_load_or_are_refused_key_by_key(values):
    """Any floats on any keys: either the scenario loads, or every problem line names a key, and
    each out-of-range, non-finite value set is among the ones named."""
    try:
        sc = load_scenario("paper", overrides=values)
    except ScenarioError as err:
        problems = _problems(err)
        for key, v in values.items():
            f = _field(key)
            if not math.isfinite(v) or not f.in_bounds(v):
                assert any(_shown(key) in p for p in problems), (key, v, problems)
        return
    for key, v in values.items():
        assert scenario_value(sc, key) == v


_junk_keys = st.one_of(st.sampled_from(FLOAT_KEYS), st.text(max_size=24), st.sampled_from([
    "string.sections.9.length", "trajectory.stations.0.1", "trajectory.stations.3.0",
    "surface.pump_rate.time.0", "formation.intrinsic_energy.depth", "hole.sections.1.cased",
    "meta.name", "meta.base", "string.sections[0]", "mud..density", "mud.density.x", ".", "=",
    "string.sections.-1.length", "numerics.reconstruction", "numerics.limiter"]))
_junk_values = st.one_of(st.text(max_size=12), st.sampled_from([
    "nan", "inf", "-inf", "1e400", "-1", "0", "true", '"x"', "[1,2]", "{time=[0],value=[1]}",
    "{time=[1,0],value=[1,2]}", "{depth=[0],time=[0],value=[1]}", "", "[]", "{}", "[[0,0,0]]",
    "1e308", "9" * 5000, "[" * 3000 + "]" * 3000, "{a=" * 400 + "1" + "}" * 400, "0x10", "1_000",
    "2026-01-01", "'''x'''", "\x00", "\udcff"]))


@settings(max_examples=150, deadline=None, database=None)
@given(pairs=st.lists(st.tuples(_junk_keys, _junk_values), max_size=3))
def test_arbitrary_overrides_load_or_raise_scenario_error(pairs):
    """`--set KEY=VALUE` with anything typed: a loaded scenario or a ScenarioError, never another
    exception (found: a >4300-digit integer and deep nesting escaped as ValueError /
    RecursionError, fixed in loader.py)."""
    try:
        load_scenario("paper", overrides=[f"{k}={v}" for k, v in pairs])
    except ScenarioError as err:
        assert _problems(err)


_leaf = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5))
_names = st.sampled_from(["time", "value", "depth", "length", "outer_diameter", "inner_diameter",
                          "diameter", "friction_factor", "name", "cased", "x", "density", "stations",
                          "sections", "base"])
_tree = st.recursive(_leaf, lambda c: st.one_of(st.lists(c, max_size=3), st.dictionaries(_names, c, max_size=3)),
                     max_leaves=10)
_tables = sorted({k.split(".")[0] for k in SCHEMA}) + ["bogus"]


@settings(max_examples=150, deadline=None, database=None)
@given(raw=st.dictionaries(st.sampled_from(_tables), st.one_of(_tree, st.dictionaries(_names, _tree, max_size=4)),
                           max_size=4))
def test_arbitrary_scenario_mapping_loads_or_raises_scenario_error(raw):
    try:
        load_scenario(raw)
    except ScenarioError as err:
        assert _problems(err)


@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 4000), junk=st.binary(max_size=8))
def test_truncated_or_spliced_scenario_file_loads_or_raises_scenario_error(tmp_path, cut, junk):
    text = (ROOT / "src/drillsim/scenario/scenarios/paper.toml").read_bytes()
    p = tmp_path / "cut.toml"
    p.write_bytes(text[:cut] + junk)
    try:
        load_scenario(str(p))
    except ScenarioError as err:
        assert any("cut.toml" in line or "=" in line or ":" in line for line in _problems(err))


# ============================================================================ subsystem laws

# physical ranges (SI)
rho_s = st.floats(800.0, 2500.0)
tau_y_s = st.floats(0.0, 30.0)
k_s = st.floats(1e-3, 5.0)
n_s = st.floats(0.2, 1.0)
d_s = st.floats(0.02, 0.3)
v_s = st.floats(1e-4, 20.0)
alpha_s = st.sampled_from([0.0, 1.0])


@FAST
@given(v=v_s, rho=rho_s, ty=tau_y_s, k=k_s, n=n_s, d=d_s, al=alpha_s)
def test_rheology_loss_is_finite_odd_and_signed_like_v(v, rho, ty, k, n, d, al):
    p = rheology.hb_pressure_gradient(v, rho, ty, k, n, d, al)
    m = rheology.hb_pressure_gradient(-v, rho, ty, k, n, d, al)
    assert math.isfinite(p) and p > 0.0
    assert m == -p
    assert rheology.hb_pressure_gradient(0.0, rho, ty, k, n, d, al) == 0.0
    dv = rheology.hb_pressure_gradient_dv(v, rho, ty, k, n, d, al)
    assert math.isfinite(dv) and dv >= 0.0


@FAST
@given(v1=v_s, v2=v_s, rho=rho_s, ty=tau_y_s, k=k_s, n=n_s, d=d_s, al=alpha_s)
def test_rheology_loss_increases_with_speed(v1, v2, rho, ty, k, n, d, al):
    lo, hi = sorted((v1, v2))
    assume(hi > lo * (1 + 1e-9))
    p_lo = rheology.hb_pressure_gradient(lo, rho, ty, k, n, d, al)
    p_hi = rheology.hb_pressure_gradient(hi, rho, ty, k, n, d, al)
    assert p_hi >= p_lo * (1 - 1e-12), (lo, hi, p_lo, p_hi)


@FAST
@given(re=st.floats(1e-6, 1e7), n=n_s)
def test_fanning_friction_factor_positive_finite(re, n):
    f = rheology.fanning_friction_factor(re, n)
    assert math.isfinite(f) and f > 0.0
    assert f >= 16.0 / re * (1 - 1e-12)  # never below the laminar value (a p-norm blend)


@FAST
@given(q=st.floats(0.0, 0.2), rho=rho_s, an=st.floats(1e-5, 2e-3), cd=st.floats(0.5, 1.0), q2=st.floats(0.0, 0.2))
def test_nozzle_loss_odd_increasing_and_its_slope(q, rho, an, cd, q2):
    dp = nozzle.nozzle_pressure_drop(q, rho, an, cd)
    assert math.isfinite(dp) and dp >= 0.0
    assert nozzle.nozzle_pressure_drop(-q, rho, an, cd) == -dp
    lo, hi = sorted((q, q2))
    assert nozzle.nozzle_pressure_drop(hi, rho, an, cd) >= nozzle.nozzle_pressure_drop(lo, rho, an, cd)
    slope = nozzle.nozzle_pressure_drop_dq(q, rho, an, cd)
    assert slope >= 0.0 and nozzle.nozzle_pressure_drop_dq(-q, rho, an, cd) == slope
    if q > 1e-6:  # a quadratic: the central difference is exact up to round-off
        h = 1e-6 * q
        fd = (nozzle.nozzle_pressure_drop(q + h, rho, an, cd) - nozzle.nozzle_pressure_drop(q - h, rho, an, cd)) / (2 * h)
        assert math.isclose(slope, fd, rel_tol=1e-6)


# the motor: flow_rel, idle speed, stall torque, beta, pumping slope
q_rel_s = st.floats(0.05, 2.0)
om_s = st.floats(1.0, 100.0)
bmax_s = st.floats(100.0, 5e4)
beta_s = st.floats(0.3, 5.0)
slope_s = st.floats(1.0, 1e4)


@FAST
@given(x1=st.floats(-300.0, 300.0), x2=st.floats(-300.0, 300.0), q=q_rel_s, om=om_s, bm=bmax_s, beta=beta_s, ps=slope_s)
def test_pdm_motor_torque_decreases_in_relative_speed(x1, x2, q, om, bm, beta, ps):
    lo, hi = sorted((x1, x2))
    b_lo = pdm.motor_torque(lo, q, om, bm, beta, ps)
    b_hi = pdm.motor_torque(hi, q, om, bm, beta, ps)
    assert math.isfinite(b_lo) and math.isfinite(b_hi)
    assert b_hi <= b_lo, (lo, hi, b_lo, b_hi)
    if hi - lo > 1e-9 * max(1.0, abs(lo), q * om):
        assert b_hi < b_lo, (lo, hi, b_lo, b_hi)   # strictly


@FAST
@given(x=st.floats(-300.0, 300.0), q=q_rel_s, om=om_s, bm=bmax_s, beta=beta_s, ps=slope_s)
def test_pdm_characteristic_inverts_and_is_continuous(x, q, om, bm, beta, ps):
    b = pdm.motor_torque(x, q, om, bm, beta, ps)
    back = pdm.relative_speed(b, q, om, bm, beta, ps)
    assert math.isclose(back, x, rel_tol=1e-9, abs_tol=1e-9 * q * om + 1e-13 * q * bm / ps)
    # continuity at the branch points, with the moduli of the branches (Lipschitz at stall,
    # Hölder of order 1/β at idle, where the torque changes sign)
    b_stall, w_idle, eps = q * bm, q * om, 1e-9 * q * om
    jump_stall = abs(pdm.motor_torque(-eps, q, om, bm, beta, ps) - pdm.motor_torque(eps, q, om, bm, beta, ps))
    assert jump_stall <= eps * ps + 2.0 * b_stall * eps / (beta * w_idle) * (1 + 1e-6) + 1e-12 * b_stall
    jump_idle = abs(pdm.motor_torque(w_idle - eps, q, om, bm, beta, ps) - pdm.motor_torque(w_idle + eps, q, om, bm, beta, ps))
    assert jump_idle <= 2.0 * b_stall * (eps / w_idle * (1 + 1e-6)) ** (1.0 / beta) + 1e-12 * b_stall
    assert pdm.motor_torque(x, 0.0, om, bm, beta, ps) == 0.0
    assert pdm.motor_torque(x, -q, om, bm, beta, ps) == 0.0


@FAST
@given(q=st.floats(0.0, 0.1), rho=rho_s, xi=st.floats(0.0, 1e6), qn=st.floats(0.005, 0.1), om=om_s)
def test_pdm_pumping_slope_and_idle_torque_non_negative(q, rho, xi, qn, om):
    v = pdm.displacement(qn, om)
    s = pdm.pumping_slope(xi, rho, q, v, om)
    assert math.isfinite(s) and s >= 0.0
    assert pdm.pumping_slope(xi, rho, -q, v, om) == 0.0


# the bit: radius, rock energy, zeta, kappa, wear flat, mu*gamma
rb_s = st.floats(0.05, 0.2)
e_s = st.floats(1e6, 5e8)
zeta_s = st.floats(0.3, 1.0)
kappa_s = st.floats(0.5, 10.0)
wear_s = st.one_of(st.just(0.0), st.floats(0.0, 0.01))
mug_s = st.floats(0.0, 1.5)
h_s = st.floats(0.0, 0.02)


@FAST
@given(h1=h_s, h2=h_s, rb=rb_s, e=e_s, z=zeta_s, k=kappa_s, w=wear_s, mg=mug_s)
def test_bit_forces_non_negative_and_increasing_in_depth_of_cut(h1, h2, rb, e, z, k, w, mg):
    lo, hi = sorted((h1, h2))
    g_lo, g_hi = bit.weight_on_bit(lo, rb, e, z, k, w, mg), bit.weight_on_bit(hi, rb, e, z, k, w, mg)
    t_lo, t_hi = bit.torque_on_bit(lo, rb, e, z, k, w, mg), bit.torque_on_bit(hi, rb, e, z, k, w, mg)
    for x in (g_lo, g_hi, t_lo, t_hi):
        assert math.isfinite(x) and x >= 0.0
    assert g_hi >= g_lo and t_hi >= t_lo
    if hi - lo > 1e-9 * max(lo, 1e-6):
        assert g_hi > g_lo and t_hi > t_lo


@FAST
@given(rb=rb_s, e=e_s, z=zeta_s, k=kappa_s, w=st.floats(1e-4, 0.01), mg=mug_s)
def test_bit_law_continuous_at_the_contact_depth(rb, e, z, k, w, mg):
    hc = w / k
    for f in (bit.weight_on_bit, bit.torque_on_bit):
        below, above = f(hc * (1 - 1e-12), rb, e, z, k, w, mg), f(hc * (1 + 1e-12), rb, e, z, k, w, mg)
        assert math.isclose(below, above, rel_tol=1e-9)


@FAST
@given(h=h_s, rb=rb_s, e=e_s, z=zeta_s, k=kappa_s, w=wear_s, mg=mug_s)
def test_bit_depth_of_cut_at_wob_inverts_the_law(h, rb, e, z, k, w, mg):
    g = bit.weight_on_bit(h, rb, e, z, k, w, mg)
    back = bit.depth_of_cut_at_wob(g, rb, e, z, k, w, mg)
    assert math.isclose(back, h, rel_tol=1e-9, abs_tol=1e-15)


@FAST
@given(push=st.floats(-1e6, 1e6, allow_subnormal=False), za=st.floats(1e3, 1e6), om=st.floats(0.0, 100.0),
       rb=rb_s, e=e_s, z=zeta_s, k=kappa_s, w=wear_s, mg=mug_s)
@example(push=2.2e-309, za=1e3, om=100.0, rb=0.1, e=100e6, z=0.8, k=0.6, w=0.0, mg=0.5)
def test_bit_against_string_meets_the_characteristic(push, za, om, rb, e, z, k, w, mg):
    h = bit.depth_of_cut_against_string(-push, za, om, rb, e, z, k, w)
    assert math.isfinite(h) and h >= 0.0
    if push <= 0.0:
        assert h == 0.0
        return
    # G_b = push − Z u with u = hΩ/2π, and G_b from the law at h
    g = bit.weight_on_bit(h, rb, e, z, k, w, mg)
    u = h * om / (2 * math.pi)
    # the floor: products of a push near the bottom of the float range go subnormal, where the
    # relative precision of a double is gone (a 1e-300 N mismatch is no physics)
    assert math.isclose(g, push - za * u, rel_tol=1e-9, abs_tol=1e-9 * push + 1e-300)
    rop = bit.rop_from_bit_speed(om, bit.torque_on_bit(h, rb, e, z, k, w, mg), rb, e, z, k, w, mg)
    assert math.isfinite(rop) and rop >= -1e-12 * om


# drawworks: hook load, brake, inertia, radius
hook_s = st.floats(0.0, 2e6)
jw_s = st.floats(10.0, 5e3)
rw_s = st.floats(0.1, 1.0)


@FAST
@given(hook=hook_s, ba=st.floats(-1e4, 1e4), jw=jw_s, rw=rw_s, dhook=st.floats(1.0, 1e5))
def test_drawworks_steady_brake_holds_and_more_hook_load_accelerates_down(hook, ba, jw, rw, dhook):
    bw = drawworks.steady_brake_torque(hook, rw, ba)
    a0 = drawworks.drum_acceleration(hook, bw, ba, jw, rw)
    assert abs(a0) <= 1e-9 * rw * (rw * hook + abs(ba)) / jw + 1e-300
    assert drawworks.drum_acceleration(hook + dhook, bw, ba, jw, rw) > a0
    assert drawworks.drum_acceleration(hook, bw + dhook, ba, jw, rw) < a0


@FAST
@given(u0=st.floats(-1.0, 1.0), dt=st.floats(1e-5, 1.0), c=st.floats(-2e6, 2e6), z=st.floats(0.0, 1e6),
       bw=st.floats(0.0, 1e6), ba=st.floats(-1e4, 1e4), jw=jw_s, rw=rw_s)
def test_drawworks_implicit_drum_step_solves_its_equation(u0, dt, c, z, bw, ba, jw, rw):
    u = drawworks.drum_velocity_implicit(u0, dt, c, z, bw, ba, jw, rw)
    assert math.isfinite(u)
    hook = c - z * u
    lhs = jw / (rw * rw) * (u - u0) / dt
    rhs = hook - (bw - ba) / rw
    scale = abs(c) + abs(z * u) + abs(bw - ba) / rw + jw / rw ** 2 * (abs(u) + abs(u0)) / dt
    assert abs(lhs - rhs) <= 1e-9 * scale


@FAST
@given(b=st.floats(0.0, 1e6), bg=st.floats(0.0, 1e6), tw=st.floats(1e-3, 100.0), dt=st.floats(0.0, 1e3))
def test_drawworks_brake_relaxes_monotonically_to_the_control(b, bg, tw, dt):
    nb = drawworks.brake_torque_update(b, bg, tw, dt)
    assert min(b, bg) - 1e-9 * max(b, bg) <= nb <= max(b, bg) + 1e-9 * max(b, bg)
    assert abs(nb - bg) <= abs(b - bg) * (1 + 1e-12)


@FAST
@given(w=st.floats(0.0, 2e3), t=st.floats(-1e6, 2e6), inc=st.floats(0.0, math.pi), dinc=st.floats(-0.01, 0.01),
       dazi=st.floats(-0.01, 0.01))
def test_friction_contact_force_non_negative(w, t, inc, dinc, dazi):
    fn = friction.contact_force(w, t, inc, dinc, dazi)
    assert math.isfinite(fn) and fn >= 0.0


@FAST
@given(fn=st.one_of(st.just(0.0), st.floats(1e-3, 1e4)), mu=st.one_of(st.just(0.0), st.floats(1e-3, 1.0)),
       u=st.floats(-5.0, 5.0), om=st.floats(-50.0, 50.0),
       d=st.floats(0.05, 0.3), eps=st.floats(1e-6, 1e-2))
def test_friction_opposes_motion_and_is_bounded_by_coulomb(fn, mu, u, om, d, eps):
    fc = friction.axial_friction(fn, mu, u, om, d, eps)
    b = friction.friction_torque(fn, mu, u, om, d, eps)
    assert math.isfinite(fc) and math.isfinite(b)
    assert fc * u >= 0.0 and b * om >= 0.0                 # signed like the velocity: opposes it
    assert abs(fc) <= mu * fn * (1 + 1e-12)
    assert abs(b) <= mu * fn * 0.5 * d * (1 + 1e-12)
    assert friction.axial_friction(fn, mu, -u, -om, d, eps) == -fc
    assert friction.friction_torque(fn, mu, -u, -om, d, eps) == -b
    # combined slip: the friction vector's magnitude never exceeds μ f_n
    assert math.hypot(fc, b / (0.5 * d)) <= mu * fn * (1 + 1e-12)


# ============================================================================ corrupt scenario files

PAPER_TOML = (ROOT / "src/drillsim/scenario/scenarios/paper.toml").read_bytes()


def _corrupt(tmp_path, kind):
    """A bad scenario file of the given kind; returns (path, a word the message must contain)."""
    p = tmp_path / f"{kind}.toml"
    if kind == "truncated":
        p.write_bytes(PAPER_TOML[:700])        # cuts a key/value pair in half
        return p, "malformed TOML"
    if kind == "malformed":
        p.write_text("[mud\ndensity = 1377.0\n")
        return p, "malformed TOML"
    if kind == "duplicate_key":
        p.write_text("[mud]\ndensity = 1.0\ndensity = 2.0\n")
        return p, "malformed TOML"
    if kind == "directory":
        p.mkdir()
        return p, "cannot read"
    if kind == "binary":
        p.write_bytes(bytes(range(256)) * 4)
        return p, "not UTF-8"
    if kind == "nul_bytes":
        p.write_bytes(b"\x00" * 64)
        return p, "malformed TOML"
    if kind == "deep_nesting":
        p.write_text("x = " + "[" * 100000 + "]" * 100000 + "\n")
        return p, "malformed TOML"
    if kind == "huge_integer":
        p.write_text("[mud]\ndensity = " + "9" * 5000 + "\n")
        return p, "malformed TOML"
    if kind == "symlink_loop":
        a, b = tmp_path / "loop_a.toml", tmp_path / "loop_b.toml"
        a.symlink_to(b)
        b.symlink_to(a)
        return a, "cannot read"
    if kind == "missing":
        return p, "no such scenario file"
    raise AssertionError(kind)


CORRUPT = ["truncated", "malformed", "duplicate_key", "directory", "binary", "nul_bytes", "deep_nesting",
           "huge_integer", "symlink_loop", "missing"]


def _cli(*args):
    return subprocess.run([DRILLSIM, *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", ["steady", "run"])
@pytest.mark.parametrize("kind", CORRUPT)
def test_corrupt_scenario_file_is_one_line_exit_2(tmp_path, kind, command):
    path, word = _corrupt(tmp_path, kind)
    args = [command, path] + (["--out", tmp_path / "out", "--no-plot", "--t-end", "0.01"] if command == "run" else [])
    proc = _cli(*args)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith("drillsim: error: ")
    assert path.name in lines[0] and word in lines[0], lines[0]
    assert proc.stdout == ""
    if command == "run":
        assert not (tmp_path / "out" / "results.csv").exists()


def test_empty_scenario_file_is_the_default_scenario(tmp_path):
    """An empty TOML file is a valid document: every key takes its schema default (Tables 1–2 of
    the paper). Loaded, it equals the shipped `paper` scenario apart from its name."""
    p = tmp_path / "empty.toml"
    p.write_bytes(b"")
    sc = load_scenario(str(p))
    paper = load_scenario("paper")
    assert sc["meta"]["name"] == "empty"
    for table in sc:
        if table != "meta":
            assert sc[table] == paper[table], table
    proc = _cli("steady", p, "--json")
    assert proc.returncode == 0, proc.stderr
    point = json.loads(proc.stdout)
    assert point["scenario"] == "empty" and point["wob_N"] == 37000.0


@pytest.mark.parametrize("value", ["9" * 5000, "[" * 3000 + "]" * 3000])
def test_monstrous_override_is_one_line_exit_2(value):
    proc = _cli("steady", "paper", "--set", f"mud.density={value}")
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "mud.density" in lines[0] and "Traceback" not in proc.stderr


# ============================================================================ long run, short span

# The margin for the resident set between the end of the first quarter and the end of a 60-s
# run. The run streams every row to disk, so nothing it holds grows with simulated time; the
# 30-minute run (docs/robustness.md) grew 0.03 MB over its last three quarters. A leak of
# one results row per output sample (100 rows/s x 14 floats, ~ 40 kB/s held as Python floats)
# would add ~ 1.8 MB over the last 45 s; 1.0 MB leaves room for allocator noise (observed
# < 0.3 MB per chunk at start) and still catches that.
RSS_MARGIN_MB = 1.0


@pytest.mark.slow
def test_long_run_short_span_bounded_and_memory_flat(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "long_run.py"), "--t-end", "60", "--chunk", "2",
                           "--window", "20", "--out", str(tmp_path), "--json", "--quiet"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout)
    b, mem = res["bounds"], res["memory"]
    assert b["bounded"] and b["nonfinite_rows"] == 0, b
    assert res["rows"] == 6001
    growth = mem["rss_growth_q1_to_end_mb"]
    if growth is None:  # no /proc: fall back to the peak, which can only grow
        growth = mem["peak_growth_q1_to_end_mb"]
    assert growth <= RSS_MARGIN_MB, mem
    d = res["drift"]
    assert math.isfinite(d["mean_wob_first_kN"]) and math.isfinite(d["mean_wob_last_kN"])
    rows = np.genfromtxt(tmp_path / "results.csv", delimiter=",", names=True)
    assert len(rows) == 6001 and np.all(np.isfinite(rows["wob_kN"]))


def test_profile_script_reports_every_part_of_a_stage():
    """scripts/profile_solver.py (docs/performance.md) runs on a real state and reports every
    kernel and every law of the reconstruction, each a finite positive time; the numbers
    themselves are measurements, not asserted."""
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "profile_solver.py"), "--t", "0.05",
                           "--calls", "3", "--repeat", "1", "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout)
    assert res["scenario"] == "fig9" and res["cells"] == 211 and abs(res["t_s"] - 0.05) < 1e-9
    assert set(res["kernels_us"]) == {"reconstruct", "interface_fluxes", "cell_rates",
                                      "step (two stages, closures, update)"}
    # the reconstruction's seven parts, and the tabulated friction law's rows beside the exact's
    assert len(res["reconstruction_ns_per_cell"]) == 8 and res["friction"] == "exact"
    assert "friction table, pipe + annulus (x 2)" in res["reconstruction_ns_per_cell"]
    for value in [*res["kernels_us"].values(), *res["reconstruction_ns_per_cell"].values()]:
        assert math.isfinite(value) and value > 0.0
