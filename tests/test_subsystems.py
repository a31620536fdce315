"""The one list of the subsystems: what build_fmu.py builds, the SSP system's components, and
the pythonfmu script each FMU is built from."""

import ast
import importlib

import pytest

from drillsim.cosim import units
from drillsim.cosim.subsystems import (
    FMU_NAMES, SUBSYSTEMS, SYSTEM_COMPONENTS, Subsystem, fmu_script, subsystem, system_components,
)
from drillsim.cosim.system import COMPONENTS


def test_the_system_holds_the_declared_instances():
    assert COMPONENTS == SYSTEM_COMPONENTS == {"string": "StringHydraulics", "drawworks": "Drawworks",
                                               "pdm": "Pdm", "bit": "Bit"}
    # the controlled system: the four and the surface controls (the autodriller, the top drive)
    controlled = system_components("DrillingSystemControlled")
    assert controlled == {**SYSTEM_COMPONENTS, "autodriller": "Autodriller", "top_drive": "TopDrive"}
    assert set(FMU_NAMES) == set(controlled.values()) | {"DrillingSystem"}
    with pytest.raises(KeyError, match="no system 'Drilling': the systems are DrillingSystem, DrillingSystemControlled"):
        system_components("Drilling")


@pytest.mark.parametrize("sub", SUBSYSTEMS, ids=lambda s: s.model)
def test_fmu_script_is_a_thin_slave_of_its_unit(sub):
    """The script names its unit and nothing else of drillsim: a slave class of the model's
    name, decorated by unit_slave(Unit), after the loader."""
    tree = ast.parse(fmu_script(sub))
    classes = [n for n in tree.body if isinstance(n, ast.ClassDef)]
    assert [c.name for c in classes] == [sub.model]
    (decorator,) = classes[0].decorator_list
    assert decorator.func.id == "unit_slave" and decorator.args[0].id == sub.unit.__name__
    imported = {(n.module, a.name) for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
    # the unit's own module: drillsim.cosim.units, or control_units for the Autodriller
    assert imported == {("pythonfmu", "Fmi2Slave"), ("drillsim.cosim.slave", "unit_slave"),
                        (sub.unit.__module__, sub.unit.__name__)}
    assert sub.unit.__module__ in ("drillsim.cosim.units", "drillsim.cosim.control_units")
    assert getattr(importlib.import_module(sub.unit.__module__), sub.unit.__name__) is sub.unit


def test_unknown_subsystem_and_bad_declarations_are_refused():
    with pytest.raises(KeyError, match="no subsystem 'TopDrve': the subsystems are StringHydraulics"):
        subsystem("TopDrve")
    with pytest.raises(TypeError, match="is not a drillsim.cosim.units.Unit"):
        Subsystem("Toy", dict, None, "not a unit")
    with pytest.raises(ValueError, match="must be a Python identifier"):
        Subsystem("Top-Drive", units.BitUnit, None, "a dash")


def test_the_results_columns_sources_follow_from_the_units_declarations():
    """Every results column but the time has one source in the four-FMU system, and the
    declarations give exactly the sources the coordinator read before they were declared (kept
    here): a TopDrive's speed and motor torque displace the string's input and surface torque."""
    from drillsim.cosim.subsystems import REQUIRED_ROLES, result_sources
    from drillsim.results import RESULT_COLUMNS, RPM
    before = {
        "rop_m_per_h": ("bit", "rop", 3600.0), "srp_m_per_h": ("drawworks", "surface_velocity", 3600.0),
        "hook_load_kN": ("drawworks", "hook_load", 1e-3), "wob_kN": ("bit", "wob", 1e-3),
        "bit_rpm": ("pdm", "bit_speed", RPM), "stator_rpm": ("pdm", "stator_speed", RPM),
        "tob_kNm": ("bit", "tob", 1e-3), "motor_flow_rel": ("pdm", "motor_flow_rel", 1.0),
        "pdm_dp_MPa": ("pdm", "pdm_pressure_drop", 1e-6),
        "standpipe_pressure_MPa": ("string", "standpipe_pressure", 1e-6),
        "bottomhole_pressure_MPa": ("string", "bottomhole_pressure", 1e-6),
        "surface_torque_kNm": ("string", "surface_torque", 1e-3), "bit_depth_m": ("bit", "bit_depth", 1.0),
        "top_drive_motor_torque_kNm": ("string", "surface_torque", 1e-3),
    }
    before_inputs = {"top_drive_rpm": ("string", "rotary_speed", RPM),
                     "autodriller_offset_kNm": ("drawworks", "control_torque_offset", 1e-3)}
    outputs, inputs = result_sources(REQUIRED_ROLES)
    assert (outputs, inputs) == (before, before_inputs)
    assert set(outputs) | set(inputs) == set(RESULT_COLUMNS[1:]) and not set(outputs) & set(inputs)
    with_drive, drive_inputs = result_sources(REQUIRED_ROLES + ("top_drive",))
    assert with_drive == {**before, "top_drive_rpm": ("top_drive", "top_drive_speed", RPM),
                          "top_drive_motor_torque_kNm": ("top_drive", "top_drive_motor_torque", 1e-3)}
    assert drive_inputs == {"autodriller_offset_kNm": before_inputs["autodriller_offset_kNm"]}
