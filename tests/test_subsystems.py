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
