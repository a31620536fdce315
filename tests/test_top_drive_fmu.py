"""The top drive as an FMU: TopDrive.fmu validated; the six-FMU system (the four drilling FMUs,
Autodriller and TopDrive) against its monolithic run on fig9 with the drive impedance-matched and
the autodriller holding the WOB, iterative (to round-off) and Gauss–Seidel (first order); the
string without a top-drive partner as before; the FMU's refusals."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy import read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from drillsim.cosim import coordinator as co  # noqa: E402
from drillsim.cosim.fmi import CosimError  # noqa: E402
from drillsim.cosim.master import Master  # noqa: E402
from drillsim.cosim.system import system_connections, write_ssd  # noqa: E402
from drillsim.cosim.units import StringHydraulicsUnit, TopDriveUnit  # noqa: E402
from drillsim.monolithic import Simulation  # noqa: E402
from drillsim.results import RESULT_COLUMNS, row_from_output  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402
from drillsim.solver.ports import TopTorsionLaw, string_alone_ports  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402
from cosim_helpers import results_nrms  # noqa: E402

# fig9 (the rock hardening by 1.5× at 1 s) with the drive's impedance law at the top and the
# autodriller holding the steady WOB estimate: no stick-slip within 10 s (bit ≥ 228 rpm)
CONTROLLED = {"top_drive.mode": "impedance", "autodriller.mode": "wob"}
SPAN = 10.0


def _overrides(parameters):
    return [f"{k}={v!r}" if not isinstance(v, str) else f'{k}="{v}"' for k, v in parameters.items()]


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = tmp_path_factory.mktemp("six")
    for name in ("StringHydraulics", "Pdm", "Bit", "Drawworks", "Autodriller", "TopDrive"):
        build_fmu.build(name, out)
    write_ssd(out / "DrillingSystemControlled.ssd", system="DrillingSystemControlled", scenario="fig9",
              fmu_folder=".")
    return out


def _monolithic(parameters, t_end=SPAN):
    sim = Simulation(load_scenario("fig9", overrides=_overrides(parameters)))
    rows = [sim.last_row] + list(sim.advance(int(round(t_end / sim.dt))))
    return np.array([row_from_output(r) for r in rows])


def _cosim(models, parameters, algorithm, t_end=SPAN):
    rows = []
    summary = co.cosimulate(models / "DrillingSystemControlled.ssd", scenario="fig9", t_end=t_end,
                            algorithm=algorithm, parameters=parameters, output_interval=0.01, on_rows=rows.extend)
    assert summary["instances"]["top_drive"] == "TopDrive"
    return np.array(rows)


def test_top_drive_fmu_validates_with_units(models):
    path = models / "TopDrive.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    units = {u.name for u in md.unitDefinitions}
    variables = {v.name: v for v in md.modelVariables}
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit in units, v.name
    assert variables["top_drive_speed"].displayUnit == "rpm"
    assert variables["top_drive.filter_corner_frequency"].unit == "Hz"
    assert variables["top_drive.mode"].type == "String"


def test_the_six_fmu_system_wires_the_top_drive_to_the_string():
    """By port name: the string's top torsional waves (both stages) to the drive, the drive's speed
    law (both stages) to the string; and the string of this system binds top_drive_partner."""
    wires = {(a, av, b, bv) for a, av, b, bv in system_connections("DrillingSystemControlled")}
    for name in ("top_torsional_invariant", "top_torsional_impedance"):
        for sfx in ("", "_predicted"):
            assert ("string", name + sfx, "top_drive", name + sfx) in wires
    for name in ("top_drive_speed", "top_drive_speed_slope", "top_drive_speed_invariant"):
        for sfx in ("", "_predictor"):
            assert ("top_drive", name + sfx, "string", name + sfx) in wires
    assert not any("top_drive" in (a, b) for a, _av, b, _bv in system_connections("DrillingSystem"))


def test_the_string_without_a_top_drive_partner_is_the_rotary_table():
    """Default: the string's top is ROTARY_TABLE (its rotary_speed input), as before there was a
    TopDrive; a top_drive_speed input changes nothing (measured identical). With
    top_drive_partner: the partner's velocity law."""
    alone = StringHydraulicsUnit()
    alone.set("scenario", "fig9")
    alone.initialise()
    assert list(alone.sim.ports) == list(string_alone_ports())
    ref = StringHydraulicsUnit()
    ref.set("scenario", "fig9")
    ref.initialise()
    alone.set("top_drive_speed", 20.0)
    alone.set("top_drive_speed_predictor", 20.0)
    for unit in (alone, ref):
        for k in range(5):
            unit.step(k * unit.dt, unit.dt)
    assert alone.values["surface_torque"] == ref.values["surface_torque"]
    partnered = StringHydraulicsUnit()
    partnered.set("scenario", "fig9")
    partnered.set("top_drive_partner", True)
    partnered.initialise()
    assert partnered.sim.ports[1] == TopTorsionLaw.VELOCITY_LAW


def test_the_top_drive_unit_holds_the_steady_state():
    """Started from the steady state and fed the string's steady waves, the drive stays at ω_g
    with its motor torque at the surface torque over 100 steps (measured 1.5e-16 relative on the
    speed, 1.7e-13 on the torque; held to 2e-12, about 10× the larger)."""
    unit = TopDriveUnit()
    unit.set("scenario", "fig9")
    unit.set("top_drive.mode", "impedance")
    unit.initialise()
    omega, torque = unit.values["top_drive_speed"], unit.values["top_drive_motor_torque"]
    for k in range(100):
        unit.step(k * unit.dt, unit.dt)
    assert abs(unit.values["top_drive_speed"] - omega) <= 2e-12 * omega
    assert abs(unit.values["top_drive_motor_torque"] - torque) <= 2e-12 * torque


def test_the_monolithic_system_unit_takes_the_top_drive_parameters():
    """DrillingSystem's [top_drive] parameters reach its solver: with the impedance law over
    fig9's hardening its top_drive_speed and top_drive_motor_torque are the monolithic run's
    (the same solver: identical) and the top speed leaves ω_g."""
    from drillsim.cosim.units import DrillingSystemUnit
    from drillsim.solver import layout as L

    unit = DrillingSystemUnit()
    unit.set("scenario", "fig9")
    unit.set("top_drive.mode", "impedance")
    unit.set("top_drive.kp", 2e4)
    unit.initialise()
    sim = Simulation(load_scenario("fig9", overrides=('top_drive.mode="impedance"', "top_drive.kp=2e4")))
    n = int(round(4.0 / unit.dt))   # past the hardening wave's arrival at the top
    unit.step(0.0, n * unit.dt)
    _t, d, _b = L.split_row(sim.advance(n)[-1])
    assert unit.get("top_drive_speed") == d[L.D_TOP_SPEED]
    assert unit.get("top_drive_motor_torque") == d[L.D_TD_TORQUE]
    assert abs(unit.get("top_drive_speed") - 12.0) > 1e-6


@pytest.fixture(scope="module")
def monolithic_controlled():
    return _monolithic(CONTROLLED)


def test_iterative_reproduces_the_monolithic_run_to_round_off(models):
    """The iterative algorithm at the solver step solves the monolithic scheme's equations, the
    drive's two Heun stages included. At Courant 0.7 (where the discrete solution does not
    amplify round-off after the hardening, docs/validation.md) over 10 s: measured ≤ 6.5e-11 nRMS
    on every column, the run's round-off floor there ≤ 4.8e-11; held to 1e-9 (15×)."""
    parameters = {**CONTROLLED, "numerics.courant": 0.7}
    err = results_nrms(_monolithic(parameters), _cosim(models, parameters, "iterative"))
    print({k: f"{v:.2e}" for k, v in err.items()})
    assert max(err.values()) < 1e-9, err


def test_iterative_at_the_default_courant_number_stays_below_the_round_off_floor(models, monolithic_controlled):
    """At Courant 0.9 the solution amplifies round-off after the hardening at 1 s; the
    co-simulation's difference is then of the order of the monolithic run's own floor (the run
    against itself started 1e-14 apart, as compare.roundoff_floor, normalised as here: ≤ 2.2e-4, hook
    load and autodriller offset). Measured over 10 s: ≤ 4.9e-4 nRMS (autodriller offset; hook
    load 2.7e-4), within 2.2× of the floor; held to 2e-3 each, 4× the measured."""
    got = _cosim(models, CONTROLLED, "iterative")
    err = results_nrms(monolithic_controlled, got)
    print({k: f"{v:.2e}" for k, v in err.items()})
    assert max(err.values()) < 2e-3, err
    # the drive acted: the impedance law moved the top speed and the motor torque
    rpm = got[:, RESULT_COLUMNS.index("top_drive_rpm")]
    assert np.ptp(rpm) > 0.1
    assert np.ptp(monolithic_controlled[:, RESULT_COLUMNS.index("top_drive_rpm")]) > 0.1


def test_gauss_seidel_is_within_one_percent_before_any_stick_slip(models, monolithic_controlled):
    """One pass per step, first-order coupling; over the 10 s the bit stays above 228 rpm (no
    stick-slip). Measured ≤ 1.4e-3 nRMS (the motor torque of the drive; WOB 4.3e-4); held to the
    1 % target (7× the measured)."""
    bit = monolithic_controlled[:, RESULT_COLUMNS.index("bit_rpm")]
    assert bit.min() > 200.0
    err = results_nrms(monolithic_controlled, _cosim(models, CONTROLLED, "gauss-seidel"))
    print({k: f"{v:.2e}" for k, v in err.items()})
    assert max(err.values()) < 1e-2, err


@pytest.mark.parametrize("name, value, also", [
    ("top_drive.mode", "sideways", {}),
    ("top_drive.inertia", 0.0, {}),
    ("top_drive.filter_corner_frequency", -1.0, {}),
    ("top_drive.ki", 0.0, {"top_drive.mode": "pi"}),
    # at or below the steady surface torque (2.9 kN·m): the drive has no steady state
    ("top_drive.torque_limit", 100.0, {"top_drive.mode": "impedance"}),
])
def test_the_fmu_refuses_bad_values_with_fmi2error(models, name, value, also):
    """A bad [top_drive] value is refused by the scenario loader (or the steady state) at
    initialisation, with fmi2Error naming the key."""
    with pytest.raises(CosimError) as err:
        Master(models / "DrillingSystemControlled.ssd", parameters={**also, name: value}).free()
    assert name in str(err.value)


def test_a_top_drive_the_string_ignores_is_refused(models):
    """A TopDrive beside a string whose top stays the rotary table would be stepped for nothing
    (and its results columns would not be the string's top): the coordinator says so."""
    with pytest.raises(CosimError, match="string.top_drive_partner is false"):
        co.Coordinator(models / "DrillingSystemControlled.ssd", scenario="fig9",
                       parameters={"string.top_drive_partner": False}).free()
