"""A toy subsystem added through its declaration alone (tests/toy_elements.py: a drag on the top
rotation): monolithic — the rotary table drives it beside the string, a top drive balances it
from the steady start, a viscous element reflects the string's torsional waves as a damper end
of its coefficient — and as an FMU of the drilling system built from the declaration."""

import sys
from pathlib import Path

import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.port_elements import ElementError, PortElement
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.solver.elements import port_element
from drillsim.solver.ensemble import Ensemble, EnsembleMismatch
from drillsim.solver.stepper import end_contexts

sys.path.insert(0, str(Path(__file__).resolve().parent))
from toy_elements import TOP_DRAG  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PI = ['top_drive.mode="pi"']
# a torque-free top (no speed loop, no inertia to speak of: J/Δt ≈ 6e-4 N·m·s against Z ≈ 319):
# the element alone stands between the string and a constant motor torque
FREE_TOP = PI + ["top_drive.kp=0.0", "top_drive.ki=1e-6", "top_drive.inertia=1e-6"]


def _col(rows, d):
    return rows[:, 1 + d]


def _pair(overrides, t_end, **element):
    sc = load_scenario("fig9", overrides=overrides)
    plain, with_element = Simulation(sc), Simulation(sc, element=TOP_DRAG.bind(**element))
    n = int(round(t_end / plain.dt))
    return plain.advance(n), with_element.advance(n)


def test_under_a_rotary_table_the_element_changes_only_the_torque_the_table_gives():
    """A prescribed top speed: the string's results identical bit for bit; the table's torque the
    string's plus T_d + c ω(0), the element's own column T_d + c ω(0)."""
    plain, dragged = _pair([], 3.0, drag=3000.0, damping=10.0)
    assert np.array_equal(plain[:, :1 + L.D_TD_TORQUE], dragged[:, :1 + L.D_TD_TORQUE])
    speed = _col(dragged, L.D_TOP_SPEED)
    assert np.allclose(_col(dragged, L.D_TOP_ELEMENT_TORQUE), 3000.0 + 10.0 * speed, rtol=0, atol=1e-9)
    assert np.allclose(_col(dragged, L.D_TD_TORQUE) - _col(plain, L.D_TD_TORQUE), 3000.0 + 10.0 * speed,
                       rtol=0, atol=1e-9)
    assert np.all(_col(plain, L.D_TOP_ELEMENT_TORQUE) == 0.0)


def test_a_top_drive_carries_a_constant_drag_from_the_steady_start():
    """The drive's speed loop starts balanced with the drag (T_i = T_m = T_s + T_d): over fig9's
    first 0.9 s the top speed is the drag-free run's to round-off and the motor torque T_d above it."""
    plain, dragged = _pair(PI, 0.9, drag=3000.0)
    speed = _col(plain, L.D_TOP_SPEED)
    assert np.max(np.abs(_col(dragged, L.D_TOP_SPEED) - speed)) <= 1e-12 * np.max(np.abs(speed))
    offset = _col(dragged, L.D_TD_TORQUE) - _col(plain, L.D_TD_TORQUE)
    assert np.max(np.abs(offset - 3000.0)) <= 1e-9 * np.max(np.abs(_col(plain, L.D_TD_TORQUE)))


@pytest.mark.parametrize("ratio", [0.0, 0.5, 1.0, 2.0])
def test_a_viscous_element_at_a_free_top_reflects_torsional_waves_as_a_damper(ratio):
    """At a torque-free top the element is a damper end: the torsional waves fig9's hardening
    sends up reflect with R = (c − Z)/(c + Z) (the down-going invariant B − Zω against the
    up-going B + Zω): −1 at c = 0, none at c = Z."""
    sc = load_scenario("fig9", overrides=FREE_TOP)
    sim = Simulation(sc)
    end_contexts(sim.U, sim.rho, sim.model.cells, sim.model.faces, sim.model.params, sim.ws.ctx_top,
                 sim.ws.ctx_bottom)
    z = sim.ws.ctx_top[L.K_ZT]
    sim = Simulation(sc, element=TOP_DRAG.bind(drag=1000.0, damping=ratio * z))
    rows = sim.advance(int(round(3.0 / sim.dt)))
    torque, speed = -_col(rows, L.D_SURF_TORQUE), _col(rows, L.D_TOP_SPEED)
    up, down = torque + z * speed, torque - z * speed
    assert np.ptp(up) > 300.0   # the waves arrived
    reflection = np.polyfit(up - up[0], down - down[0], 1)[0]
    assert reflection == pytest.approx((ratio - 1.0) / (ratio + 1.0), abs=1e-6)


def test_bad_element_values_and_declarations_are_refused_by_name():
    with pytest.raises(ElementError, match="drag = -1.0: below its minimum"):
        TOP_DRAG.bind(drag=-1.0)
    with pytest.raises(ElementError, match="damping = nan"):
        TOP_DRAG.bind(damping=float("nan"))
    with pytest.raises(ElementError, match="no parameter stiffness .*drag, damping"):
        TOP_DRAG.bind(stiffness=1.0)
    with pytest.raises(ElementError, match="compiled with"):
        PortElement("Plain", "a Python law", lambda *a: None, TOP_DRAG.parameters, TOP_DRAG.defaults)
    with pytest.raises(ElementError, match="below its minimum"):
        PortElement("Bad", "negative default", TOP_DRAG.law, TOP_DRAG.parameters, (-5.0, 0.0))


@port_element
def _nan_element(invariant, impedance, dt, params, out):
    out[0] = invariant * params[0]
    out[1] = impedance


def test_an_element_whose_steady_torque_is_not_finite_is_refused():
    from drillsim.cosim.units import Var
    element = PortElement("NanTorque", "a law that multiplies C", _nan_element,
                          (Var("gain", "parameter", "1", "gain"),), (1.0,)).bind(gain=1e308)
    with pytest.raises(ValueError, match="NanTorque: its torque at the steady top speed is"):
        Simulation(load_scenario("fig9", overrides=['top_drive.mode="pi"', "top_drive.torque_limit=1e12"]),
                   element=element)


def test_a_declaration_runs_with_its_defaults_and_anything_else_is_refused():
    sc = load_scenario("fig9")
    rows = Simulation(sc, element=TOP_DRAG).advance(6)
    assert np.all(_col(rows, L.D_TOP_ELEMENT_TORQUE) == 2000.0)   # the declared default drag
    with pytest.raises(TypeError, match="not a port element"):
        Simulation(sc, element=TOP_DRAG.law)


def test_the_runs_of_an_ensemble_share_their_element():
    sc = load_scenario("fig9")
    with pytest.raises(EnsembleMismatch, match="another top port element"):
        Ensemble([Simulation(sc), Simulation(sc, element=TOP_DRAG.bind())])
    runs = [Simulation(sc, element=TOP_DRAG.bind(drag=500.0)) for _ in range(2)]
    single = Simulation(sc, element=TOP_DRAG.bind(drag=500.0)).advance(60)
    out = Ensemble(runs).advance(60)
    assert np.array_equal(out[1], single)


# ----------------------------------------------------------------------------- as an FMU

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402


@pytest.fixture(scope="module")
def element_fmu(tmp_path_factory):
    return build_fmu.build_element(TOP_DRAG, tmp_path_factory.mktemp("element"))


def test_the_element_system_fmu_is_declared_from_the_element(element_fmu):
    assert element_fmu.name == "DrillingSystemTopDrag.fmu"
    assert validate_fmu(str(element_fmu)) == []
    md = read_model_description(str(element_fmu))
    variables = {v.name: v for v in md.modelVariables}
    drag = variables["TopDrag.drag"]
    assert (drag.causality, drag.unit, float(drag.start), float(drag.min)) == ("parameter", "N.m", 2000.0, 0.0)
    assert variables["TopDrag.damping"].unit == "N.m.s"
    torque = variables["top_element_torque"]
    assert (torque.causality, torque.unit, torque.displayUnit) == ("output", "N.m", "kN.m")
    assert {"wob", "rop", "surface_torque", "top_drive_motor_torque"} <= set(variables)


def test_the_element_system_fmu_matches_its_monolithic_run(element_fmu):
    """fmpy simulate of the FMU with the drag set through its parameters, against Simulation with
    the bound declaration: the same solver, 2 ulps of each output's largest value."""
    overrides = PI
    sim = Simulation(load_scenario("fig9", overrides=overrides), element=TOP_DRAG.bind(drag=4000.0, damping=50.0))
    rows = sim.advance(int(round(1.5 / sim.dt)))
    result = simulate_fmu(str(element_fmu), stop_time=1.5, output_interval=sim.dt * sim.model.out_every,
                          start_values={"scenario": "fig9", "top_drive.mode": "pi", "TopDrag.drag": 4000.0,
                                        "TopDrag.damping": 50.0})
    idx = [int(np.argmin(np.abs(result["time"] - t))) for t in rows[:, 0]]
    pairs = {"top_element_torque": L.D_TOP_ELEMENT_TORQUE, "top_drive_motor_torque": L.D_TD_TORQUE,
             "top_drive_speed": L.D_TOP_SPEED, "wob": L.D_WOB, "surface_torque": L.D_SURF_TORQUE}
    for name, d in pairs.items():
        expected = _col(rows, d)
        assert np.max(np.abs(result[name][idx] - expected)) <= 2 * np.spacing(np.max(np.abs(expected))), name
    assert _col(rows, L.D_TOP_ELEMENT_TORQUE)[0] == pytest.approx(4000.0 + 50.0 * _col(rows, L.D_TOP_SPEED)[0])
