"""Tests of drillsim.scenario: shipped files, inheritance, overrides, validation, schedules."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drillsim.scenario import (
    SCHEMA,
    ScenarioError,
    load_scenario,
    scenario_value,
    schedule_arrays,
    shipped_scenarios,
)
from drillsim.scenario.schema import Field

SHIPPED = ["fig10", "fig11", "fig12", "fig13", "fig13-autodriller", "fig9", "paper"]
STEP_180 = {"time": [0.0, 1.0, 1.0], "value": [120e6, 120e6, 180e6]}

PAPER_VALUES = {
    "string.sections.0.length": 2000.0,
    "string.sections.0.outer_diameter": 0.127,
    "string.sections.0.inner_diameter": 0.107,
    "string.sections.1.length": 110.0,
    "string.sections.1.outer_diameter": 0.165,
    "string.sections.1.inner_diameter": 0.076,
    "hole.sections.0.depth": 1600.0,
    "hole.sections.0.diameter": 0.225,
    "hole.sections.0.friction_factor": 0.27,
    "hole.sections.0.cased": True,
    "hole.sections.0.wall_shear_modulus": 8e9,
    "hole.sections.1.depth": 2110.0,
    "hole.sections.1.diameter": 0.2159,
    "hole.sections.1.friction_factor": 0.4,
    "hole.sections.1.cased": False,
    "trajectory.stations": [[0.0, 0.0, 0.0]],
    "mud.density": 1377.0,
    "mud.sound_speed": 1400.0,
    "mud.yield_stress": 0.8,
    "mud.consistency": 0.3,
    "mud.flow_index": 0.6,
    "mud.reference_pressure": 0.0,
    "steel.density": 7850.0,
    "steel.youngs_modulus": 2.1e11,
    "steel.poisson_ratio": 0.3,
    "pdm.rated_flow": 0.025,
    "pdm.idle_speed": 20.94,
    "pdm.stall_torque": 5700.0,
    "pdm.nonlinearity": 2.0,
    "pdm.rotor_inertia": 0.615,
    "pdm.drag_coefficient": 1e5,
    "pdm.pressure_slope": None,
    "bit.diameter": 0.2159,
    "bit.nozzle_area": 500e-6,
    "bit.discharge_coefficient": 0.95,
    "bit.wob_initial": 37e3,
    "bit.wear_flat_width": 0.0,
    "bit.cutting_ratio": 0.7,
    "bit.contact_slope": 5.0,
    "bit.wear_friction": 0.6,
    "bit.orientation_constant": 1.0,
    "formation.intrinsic_energy": 120e6,
    "drawworks.drum_inertia": 600.0,
    "drawworks.drum_radius": 0.325,
    "drawworks.brake_time_constant": 2.0,
    "drawworks.block_torque": 0.0,
    "surface.pump_rate": 0.025,
    "surface.back_pressure": 0.0,
    "surface.rotary_speed": 12.0,
    "surface.control_torque_offset": 0.0,
    "numerics.cell_length": 10.0,
    "numerics.courant": 0.9,
    "numerics.t_end": 60.0,
    "numerics.output_interval": 0.01,
    "numerics.elastic_areas": True,
    "numerics.reconstruction": "muscl",
    "numerics.limiter": "mc",
    "numerics.gravity": 9.81,
}


def problems_of(overrides=(), scenario="paper"):
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario, overrides=overrides)
    err = info.value
    assert err.problems, "a ScenarioError must carry at least one problem"
    assert str(err) == "\n".join(err.problems)
    for p in err.problems:
        assert "\n" not in p, f"problem spans lines: {p!r}"
    return err.problems


# ---------------------------------------------------------------------------------------------
# Shipped scenarios


def test_shipped_scenarios_list():
    assert shipped_scenarios() == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads(name):
    sc = load_scenario(name)
    assert sc["meta"]["name"] == name
    assert sc["meta"]["description"]
    json.dumps(sc)  # plain data
    # every key of the schema is present, list items with all their fields
    for key, field in SCHEMA.items():
        if "[]" in key:
            list_key, _, item_key = key.partition("[].")
            for item in scenario_value(sc, list_key):
                assert item_key in item
        else:
            scenario_value(sc, key)


@pytest.mark.parametrize("key", sorted(PAPER_VALUES))
def test_paper_values(key):
    assert scenario_value(load_scenario("paper"), key) == PAPER_VALUES[key]


def test_paper_description_and_t_end():
    sc = load_scenario("paper")
    assert sc["meta"]["description"] == (
        "Tables 1–2 of Tikhonov et al. (2019): steady drilling, vertical well")
    assert sc["meta"]["base"] is None
    assert sc["numerics"]["t_end"] == 60.0


def test_schema_defaults_are_the_paper():
    paper, empty = load_scenario("paper"), load_scenario({})
    paper.pop("meta"), empty.pop("meta")
    assert paper == empty


def test_fig9_inherits_the_paper():
    paper, fig9 = load_scenario("paper"), load_scenario("fig9")
    assert fig9["string"] == paper["string"]
    assert fig9["hole"] == paper["hole"]
    assert fig9["meta"]["base"] == "paper"
    assert fig9["formation"]["intrinsic_energy"] == STEP_180
    rest = {k: v for k, v in fig9.items() if k not in ("meta", "formation")}
    assert rest == {k: v for k, v in paper.items() if k not in ("meta", "formation")}


def test_figure_differences():
    assert load_scenario("fig10")["formation"]["intrinsic_energy"] == {
        "time": [0.0, 1.0, 1.0], "value": [120e6, 120e6, 150e6]}
    fig11 = load_scenario("fig11")
    assert fig11["bit"]["wear_flat_width"] == 2.1e-3
    assert fig11["formation"]["intrinsic_energy"] == STEP_180
    fig12 = load_scenario("fig12")
    assert fig12["trajectory"]["stations"] == [
        [0.0, 0.0, 0.0], [780.0, 0.0, 0.0], [1270.0, 32.0, 0.0], [2110.0, 32.0, 0.0]]
    assert fig12["formation"]["intrinsic_energy"] == STEP_180
    fig13 = load_scenario("fig13")
    assert fig13["surface"]["control_torque_offset"] == {
        "time": [0.0, 1.0, 1.0], "value": [0.0, 0.0, -4500.0]}
    assert fig13["formation"]["intrinsic_energy"] == 120e6


@pytest.mark.parametrize("key", [
    "bit.wob_initial", "bit.wear_flat_width", "formation.intrinsic_energy",
    "surface.rotary_speed", "surface.pump_rate", "mud.sound_speed", "numerics.cell_length",
])
def test_required_keys_exist(key):
    assert key in SCHEMA
    f = SCHEMA[key]
    assert isinstance(f, Field) and f.key == key and f.description and f.unit
    scenario_value(load_scenario("paper"), key)


def test_schema_field_attributes():
    f = SCHEMA["bit.wob_initial"]
    assert (f.kind, f.default, f.unit, f.exclusive_minimum) == ("float", 37e3, "N", 0.0)
    assert SCHEMA["numerics.limiter"].choices == ("mc", "minmod", "superbee", "vanleer")
    assert "degree" in SCHEMA["trajectory.stations"].description.lower()
    assert SCHEMA["pdm.pressure_slope"].optional
    assert SCHEMA["formation.intrinsic_energy"].kind == "time_or_depth_schedule"
    assert SCHEMA["surface.pump_rate"].kind == "time_schedule"


# ---------------------------------------------------------------------------------------------
# Overrides


def test_override_changes_values():
    sc = load_scenario("paper", overrides=("bit.wob_initial=52e3", "numerics.limiter=minmod",
                                            'meta.description="x"', "numerics.elastic_areas=false",
                                            "pdm.pressure_slope=1.5e3"))
    assert sc["bit"]["wob_initial"] == 52e3
    assert sc["numerics"]["limiter"] == "minmod"  # bare string
    assert sc["meta"]["description"] == "x"
    assert sc["numerics"]["elastic_areas"] is False
    assert sc["pdm"]["pressure_slope"] == 1.5e3


def test_override_on_inherited_scenario_and_spaces():
    sc = load_scenario("fig9", overrides=[" bit.wob_initial = 40000 "])
    assert sc["bit"]["wob_initial"] == 40000.0
    assert isinstance(sc["bit"]["wob_initial"], float)


def test_override_list_index():
    sc = load_scenario("paper", overrides=("string.sections.1.length=100",
                                            "hole.sections.0.friction_factor=0.3",
                                            "trajectory.stations.0.1=0.5",
                                            "hole.sections[1].name=\"reservoir\""))
    assert sc["string"]["sections"][1]["length"] == 100.0
    assert sc["string"]["sections"][0]["length"] == 2000.0
    assert sc["hole"]["sections"][0]["friction_factor"] == 0.3
    assert sc["trajectory"]["stations"][0][1] == 0.5
    assert sc["hole"]["sections"][1]["name"] == "reservoir"


def test_override_list_index_into_defaults(tmp_path):
    p = tmp_path / "bare.toml"
    p.write_text("[bit]\nwob_initial = 40e3\n")
    sc = load_scenario(p, overrides=["string.sections.0.length=1990"])
    assert sc["string"]["sections"][0]["length"] == 1990.0
    assert sc["meta"]["name"] == "bare"


def test_override_inline_table():
    sc = load_scenario("paper", overrides=["surface.rotary_speed={time=[0,1,1], value=[12,12,8]}",
                                           "formation.intrinsic_energy={depth=[0, 2110], value=[1e8, 2e8]}"])
    assert sc["surface"]["rotary_speed"] == {"time": [0.0, 1.0, 1.0], "value": [12.0, 12.0, 8.0]}
    assert sc["formation"]["intrinsic_energy"] == {"depth": [0.0, 2110.0], "value": [1e8, 2e8]}
    sc = load_scenario("fig9", overrides=["formation.intrinsic_energy.value.2=200e6"])
    assert sc["formation"]["intrinsic_energy"]["value"] == [120e6, 120e6, 200e6]


def test_override_whole_list():
    sc = load_scenario("paper", overrides=[
        "string.sections=[{name='pipe', length=2100, outer_diameter=0.127, inner_diameter=0.1}]"])
    assert len(sc["string"]["sections"]) == 1
    assert sc["string"]["sections"][0]["length"] == 2100.0


def test_override_mapping():
    sc = load_scenario("paper", overrides={"bit.wob_initial": 50e3, "string.sections.0.length": 1900})
    assert sc["bit"]["wob_initial"] == 50e3
    assert sc["string"]["sections"][0]["length"] == 1900.0


@pytest.mark.parametrize("override, names", [
    ("bit.wob_size=3", "bit.wob_size"),
    ("bits.wob_initial=3", "bits"),
    ("string.sections.0.colour=1", "string.sections[0].colour"),
    ("string.sections.7.length=1", "7"),
    ("bit.wob_initial.x=1", "bit.wob_initial.x"),
    ("bit.wob_initial", "bit.wob_initial"),
    ("surface.pump_rate.time=[0]", "surface.pump_rate"),
    ("meta.base=\"fig9\"", "meta.base"),
])
def test_bad_override(override, names):
    problems = problems_of([override])
    assert len(problems) == 1
    assert override in problems[0] and names in problems[0]


def test_all_bad_overrides_reported():
    problems = problems_of(["nonsense", "bit.wob_size=1", "bit.wob_initial=-1.0"])
    assert len(problems) == 3
    assert any("nonsense" in p for p in problems)
    assert any("bit.wob_size" in p for p in problems)
    assert any(p.startswith("bit.wob_initial = -1.0") for p in problems)


# ---------------------------------------------------------------------------------------------
# Validation: every problem names the key and the value


@pytest.mark.parametrize("overrides, fragments", [
    # range of a number
    (["bit.wob_initial=-5.0"], ["bit.wob_initial = -5.0: must be > 0"]),
    (["bit.wob_initial=0"], ["bit.wob_initial = 0", "> 0"]),
    (["string.sections.0.length=0"], ["string.sections[0].length = 0", "> 0"]),
    (["string.sections.1.outer_diameter=-0.1"], ["string.sections[1].outer_diameter = -0.1"]),
    (["hole.sections.1.diameter=0"], ["hole.sections[1].diameter = 0", "> 0"]),
    (["hole.sections.0.friction_factor=-0.1"], ["hole.sections[0].friction_factor = -0.1", ">= 0"]),
    (["bit.discharge_coefficient=1.5"], ["bit.discharge_coefficient = 1.5", "(0, 1]"]),
    (["mud.flow_index=2.5"], ["mud.flow_index = 2.5", "(0, 2]"]),
    (["steel.poisson_ratio=0.5"], ["steel.poisson_ratio = 0.5", "[0, 0.5)"]),
    (["numerics.courant=0"], ["numerics.courant = 0"]),
    (["pdm.pressure_slope=-1.0"], ["pdm.pressure_slope = -1.0", ">= 0"]),
    (["numerics.limiter=\"fancy\""], ["numerics.limiter = \"fancy\"", "must be one of"]),
    # NaN and inf
    (["mud.density=nan"], ["mud.density = nan", "finite"]),
    (["numerics.t_end=inf"], ["numerics.t_end = inf", "finite"]),
    (["drawworks.block_torque=-inf"], ["drawworks.block_torque = -inf", "finite"]),
    # ID >= OD
    (["string.sections.1.inner_diameter=0.2"],
     ["string.sections[1].inner_diameter = 0.2: must be smaller than outer_diameter 0.165"]),
    (["string.sections.0.inner_diameter=0.127"],
     ["string.sections[0].inner_diameter = 0.127", "0.127"]),
    # string longer than the hole
    (["string.sections.0.length=2100"], ["string.sections", "2210.0", "2110.0"]),
    # hole narrower than the string where they overlap
    (["hole.sections.1.diameter=0.15"],
     ["hole.sections[1].diameter = 0.15", "string.sections[1].outer_diameter = 0.165"]),
    (["hole.sections.1.diameter=0.165"],  # zero annulus is refused too
     ["hole.sections[1].diameter = 0.165", "string.sections[1].outer_diameter = 0.165"]),
    (["hole.sections.0.diameter=0.12"],
     ["hole.sections[0].diameter = 0.12", "string.sections[0].outer_diameter = 0.127"]),
    # hole depths
    (["hole.sections.1.depth=1500"], ["hole.sections[1].depth = 1500.0", "1600.0"]),
    # survey
    (["trajectory.stations=[[0,0,0],[800,10,0],[700,20,0]]"],
     ["trajectory.stations[2][0] = 700", "increase", "800.0"]),
    (["trajectory.stations=[[0,0,0],[800,10,0],[800,20,0]]"], ["trajectory.stations[2][0] = 800"]),
    (["trajectory.stations=[[10,0,0]]"], ["trajectory.stations[0][0] = 10", "0"]),
    (["trajectory.stations=[[0,0,0],[100,190,0]]"], ["trajectory.stations[1][1] = 190", "180"]),
    (["trajectory.stations=[[0,0,360]]"], ["trajectory.stations[0][2] = 360", "360"]),
    (["trajectory.stations=[[0,0]]"], ["trajectory.stations[0] = [0, 0]"]),
    (["trajectory.stations=[]"], ["trajectory.stations = []"]),
    # schedules
    (["surface.pump_rate={time=[0,2,1], value=[0.02,0.02,0.02]}"],
     ["surface.pump_rate.time[2] = 1", "non-decreasing", "2.0"]),
    (["surface.pump_rate={time=[-1,2], value=[0.02,0.02]}"], ["surface.pump_rate.time[0] = -1"]),
    (["surface.pump_rate={time=[0,1], value=[0.02,-0.02]}"],
     ["surface.pump_rate.value[1] = -0.02", ">= 0"]),
    (["surface.pump_rate={time=[0,1], value=[0.02]}"], ["surface.pump_rate = {time = [0, 1]", "length"]),
    (["surface.pump_rate={time=[], value=[]}"], ["surface.pump_rate.time = []", "at least one"]),
    (["surface.pump_rate={depth=[0], value=[0.02]}"], ["surface.pump_rate.depth: unknown key"]),
    (["formation.intrinsic_energy={time=[0], depth=[0], value=[1e8]}"],
     ["formation.intrinsic_energy = ", "not both"]),
    (["formation.intrinsic_energy={depth=[0, 5], value=[1e8, 0]}"],
     ["formation.intrinsic_energy.value[1] = 0", "> 0"]),
    (["surface.rotary_speed=\"fast\""], ["surface.rotary_speed = \"fast\"", "number"]),
    # wrong types
    (["bit.wob_initial=true"], ["bit.wob_initial = true", "boolean"]),
    (["bit.wob_initial=\"heavy\""], ["bit.wob_initial = \"heavy\"", "number"]),
    (["bit.wob_initial=[1, 2]"], ["bit.wob_initial = [1, 2]", "number"]),
    (["numerics.elastic_areas=1"], ["numerics.elastic_areas = 1", "true or false"]),
    (["hole.sections.0.cased=\"yes\""], ["hole.sections[0].cased = \"yes\""]),
    (["meta.description=3"], ["meta.description = 3", "string"]),
    (["string.sections.0.name=3"], ["string.sections[0].name = 3", "string"]),
    (["bit=3"], ["bit = 3", "table"]),
    (["string.sections=3"], ["string.sections = 3", "list"]),
    (["string.sections=[]"], ["string.sections = []"]),
    (["string.sections=[3]"], ["string.sections[0] = 3", "table"]),
    (["string.sections=[{length=2000, outer_diameter=0.127}]"],
     ["string.sections[0].inner_diameter", "missing"]),
])
def test_validation_message_names_key_and_value(overrides, fragments):
    problems = problems_of(overrides)
    text = "\n".join(problems)
    for frag in fragments:
        assert frag in text, f"{frag!r} not in {text!r}"
    # the first fragment (the key) starts a line: each problem leads with its key
    assert any(p.startswith(fragments[0].split(" ")[0]) for p in problems)


def test_int_is_fine_for_float():
    sc = load_scenario("paper", overrides=["bit.wob_initial=40000", "trajectory.stations=[[0,0,0],[1000,3,45]]"])
    assert sc["bit"]["wob_initial"] == 40000.0 and isinstance(sc["bit"]["wob_initial"], float)
    assert sc["trajectory"]["stations"][1] == [1000.0, 3.0, 45.0]


def test_unknown_keys_in_file(tmp_path):
    p = tmp_path / "typos.toml"
    p.write_text(
        'colour = "red"\n'
        "[bit]\nwob_size = 3.0\n"
        "[numerix]\ncourant = 0.5\n"
        "[[string.sections]]\nname = 'pipe'\nlength = 2000.0\nouter_diameter = 0.127\n"
        "inner_diameter = 0.107\nwall = 1\n"
    )
    problems = problems_of(scenario=p)
    assert "colour: unknown key" in problems
    assert "bit.wob_size: unknown key (did you mean bit.wob_initial?)" in problems or any(
        p_.startswith("bit.wob_size: unknown key") for p_ in problems)
    assert any(p_.startswith("numerix: unknown key") for p_ in problems)
    assert any(p_.startswith("string.sections[0].wall: unknown key") for p_ in problems)
    assert len(problems) == 4


def test_several_problems_reported_at_once():
    problems = problems_of([
        "bit.wob_initial=-5.0",
        "string.sections.1.inner_diameter=0.2",
        "mud.density=true",
        "numerics.limiter=\"fancy\"",
        "surface.pump_rate={time=[1,0], value=[1,1]}",
        "trajectory.stations=[[0,0,0],[50,0,0],[40,0,0]]",
        "string.sections.0.length=2100",
        "hole.sections.1.diameter=0.15",
    ])
    expected = ["bit.wob_initial = -5.0", "string.sections[1].inner_diameter = 0.2",
                "mud.density = true", "numerics.limiter", "surface.pump_rate.time[1] = 0",
                "trajectory.stations[2][0] = 40", "string.sections: total length",
                "hole.sections[1].diameter = 0.15"]
    for e in expected:
        assert sum(p.startswith(e) for p in problems) == 1, (e, problems)
    assert len(problems) == len(expected)


@pytest.mark.parametrize("key", sorted(k for k, f in SCHEMA.items()
                                       if f.kind == "float" and "[]" not in k))
@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_non_finite_refused_everywhere(key, bad):
    problems = problems_of([f"{key}={bad}"])
    assert problems == [f"{key} = {bad}: must be a finite number"]


# ---------------------------------------------------------------------------------------------
# Files, names, bases


def test_malformed_toml(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[bit\nwob_initial = = 3\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert "broken.toml" in str(info.value) and "malformed TOML" in str(info.value)
    assert len(info.value.problems) == 1


def test_not_utf8(tmp_path):
    p = tmp_path / "latin.toml"
    p.write_bytes(b'[meta]\ndescription = "caf\xe9"\n')
    with pytest.raises(ScenarioError, match="latin.toml"):
        load_scenario(p)


def test_missing_and_unreadable_file(tmp_path):
    with pytest.raises(ScenarioError, match="nothere.toml"):
        load_scenario(tmp_path / "nothere.toml")
    with pytest.raises(ScenarioError, match=str(tmp_path.name)):
        load_scenario(tmp_path)  # a directory


def test_unknown_shipped_name():
    with pytest.raises(ScenarioError) as info:
        load_scenario("fig99")
    assert "fig99" in str(info.value) and "paper" in str(info.value)


def test_unknown_base(tmp_path):
    p = tmp_path / "child.toml"
    p.write_text('[meta]\nbase = "papper"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert "papper" in str(info.value) and "child.toml" in str(info.value)


def test_base_by_relative_path_and_chain(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.toml").write_text(
        '[meta]\nbase = "fig9"\ndescription = "a"\n[bit]\nwob_initial = 40e3\n')
    (tmp_path / "sub" / "b.toml").write_text(
        '[meta]\nbase = "../a.toml"\n[mud]\ndensity = 1200.0\n'
        "[[string.sections]]\nlength = 2100.0\nouter_diameter = 0.127\ninner_diameter = 0.1\n")
    sc = load_scenario(tmp_path / "sub" / "b.toml")
    # a description is not inherited: b's says what b is
    assert sc["meta"] == {"name": "b", "description": "b (from ../a.toml)", "base": "../a.toml"}
    assert sc["mud"]["density"] == 1200.0
    assert sc["mud"]["sound_speed"] == 1400.0  # tables merge key by key
    assert sc["bit"]["wob_initial"] == 40e3  # from a
    assert sc["formation"]["intrinsic_energy"] == STEP_180  # from fig9
    assert sc["string"]["sections"] == [  # lists replace whole
        {"name": "section 0", "length": 2100.0, "outer_diameter": 0.127, "inner_diameter": 0.1}]


def test_schedule_replaced_whole_by_child(tmp_path):
    p = tmp_path / "depth.toml"
    p.write_text('[meta]\nbase = "fig9"\n[formation]\n'
                 "intrinsic_energy = { depth = [0.0, 2110.0], value = [1e8, 2e8] }\n")
    assert load_scenario(p)["formation"]["intrinsic_energy"] == {
        "depth": [0.0, 2110.0], "value": [1e8, 2e8]}


def test_base_cycle(tmp_path):
    (tmp_path / "x.toml").write_text('[meta]\nbase = "y.toml"\n')
    (tmp_path / "y.toml").write_text('[meta]\nbase = "x.toml"\n')
    with pytest.raises(ScenarioError, match="cycle") as info:
        load_scenario(tmp_path / "x.toml")
    assert "x.toml -> y.toml -> x.toml" in str(info.value)
    (tmp_path / "self.toml").write_text('[meta]\nbase = "self.toml"\n')
    with pytest.raises(ScenarioError, match="cycle"):
        load_scenario(tmp_path / "self.toml")


def test_meta_name_from_file(tmp_path):
    p = tmp_path / "named.toml"
    p.write_text('[meta]\nname = "custom"\nbase = "paper"\n')
    assert load_scenario(p)["meta"]["name"] == "custom"
    child = tmp_path / "child.toml"
    child.write_text('[meta]\nbase = "named.toml"\n')
    sc = load_scenario(child)  # name and base are not inherited
    assert sc["meta"]["name"] == "child" and sc["meta"]["base"] == "named.toml"


# ---------------------------------------------------------------------------------------------
# Schedules and lookup


def test_schedule_arrays_constant():
    k, v, kind = schedule_arrays(120e6)
    assert kind == "time" and k.dtype == np.float64 and v.dtype == np.float64
    assert k.tolist() == [0.0] and v.tolist() == [120e6]
    k, v, kind = schedule_arrays(3)
    assert v.dtype == np.float64 and v.tolist() == [3.0]


def test_schedule_arrays_time_table():
    k, v, kind = schedule_arrays(load_scenario("fig9")["formation"]["intrinsic_energy"])
    assert kind == "time"
    np.testing.assert_array_equal(k, [0.0, 1.0, 1.0])
    np.testing.assert_array_equal(v, [120e6, 120e6, 180e6])
    assert k.dtype == v.dtype == np.float64


def test_schedule_arrays_depth_table():
    k, v, kind = schedule_arrays({"depth": [0, 1000, 1000], "value": [1e8, 1e8, 2e8]})
    assert kind == "depth"
    np.testing.assert_array_equal(k, [0.0, 1000.0, 1000.0])
    np.testing.assert_array_equal(v, [1e8, 1e8, 2e8])
    assert k.dtype == np.float64


@pytest.mark.parametrize("bad", ["fast", True, {"time": [0, 1], "value": [1]}, {"value": [1]},
                                 {"time": [], "value": []}, None])
def test_schedule_arrays_refuses(bad):
    with pytest.raises(ScenarioError, match=r"^schedule = .+: must be a number or a table \{time = "):
        schedule_arrays(bad)


def test_scenario_value():
    sc = load_scenario("paper")
    assert scenario_value(sc, "bit.wob_initial") == 37e3
    assert scenario_value(sc, "string.sections.1.length") == 110.0
    assert scenario_value(sc, "string.sections[1].outer_diameter") == 0.165
    with pytest.raises(KeyError, match="bit.nope"):
        scenario_value(sc, "bit.nope")
    with pytest.raises(KeyError, match=r"string\.sections\.5\.length: not in the scenario"):
        scenario_value(sc, "string.sections.5.length")


def test_loaded_dict_is_independent_of_schema_defaults():
    sc = load_scenario({})
    sc["string"]["sections"][0]["length"] = 1.0
    assert load_scenario({})["string"]["sections"][0]["length"] == 2000.0


# ---------------------------------------------------------------------------------------------
# Property: any float on a numeric key either loads or raises ScenarioError


NUMERIC_KEYS = [
    "bit.wob_initial", "bit.wear_flat_width", "bit.discharge_coefficient", "mud.sound_speed",
    "mud.flow_index", "steel.poisson_ratio", "numerics.cell_length", "numerics.courant",
    "pdm.pressure_slope", "drawworks.block_torque", "string.sections.1.inner_diameter",
    "string.sections.0.length", "hole.sections.1.diameter", "hole.sections.0.depth",
    "trajectory.stations.0.0", "trajectory.stations.0.1", "trajectory.stations.0.2",
    "surface.pump_rate", "formation.intrinsic_energy", "surface.rotary_speed",
]


def _shown(key):
    """How the loader names a key in its messages: list items as [i]."""
    parts = key.split(".")
    return parts[0] + "".join(f"[{p}]" if p.isdigit() else f".{p}" for p in parts[1:])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(assignments=st.lists(
    st.tuples(st.sampled_from(NUMERIC_KEYS),
              st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**6, 10**6)),
    min_size=1, max_size=4))
def test_random_numbers_load_or_scenario_error(assignments):
    overrides = [f"{k}={v!r}" for k, v in assignments]
    final = dict(assignments)  # the last assignment of a key wins
    try:
        sc = load_scenario("paper", overrides=overrides)
    except ScenarioError as err:
        assert err.problems and all("\n" not in p for p in err.problems)
        # each problem names a key that was set (a list item by its list: the cross-checks of
        # the string's, hole's and survey's lengths name the list), each non-finite value its own
        named = {".".join(k.split(".")[:2]) for k in final}
        for p in err.problems:
            assert any(n in p for n in named), (p, final)
        for k, v in final.items():
            if not math.isfinite(v):
                assert f"{_shown(k)} = {v!r}: must be a finite number" in err.problems, (k, err.problems)
        return
    json.dumps(sc, allow_nan=False)  # nothing non-finite got through
    for k, v in final.items():
        assert math.isfinite(v)
        assert scenario_value(sc, k) == float(v)


@settings(max_examples=100, deadline=None)
@given(key=st.sampled_from(NUMERIC_KEYS),
       value=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_non_finite_always_refused(key, value):
    says = f"{_shown(key)} = {value!r}: must be a finite number"
    for overrides in ([f"{key}={value!r}"], {key: value}):
        with pytest.raises(ScenarioError) as err:
            load_scenario("paper", overrides=overrides)
        assert says in err.value.problems, err.value.problems


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=40))
def test_random_override_text_never_crashes(text):
    """Any text as an override: loaded, or refused with one problem that quotes it as typed
    (`malformed` when it has no '=')."""
    try:
        load_scenario("paper", overrides=[text])
    except ScenarioError as err:
        typed = "`" + text.replace("\n", "\\n").replace("\r", "\\r") + "`"
        assert len(err.problems) == 1 and typed in err.problems[0], (text, err.problems)
        if "=" not in text:
            assert err.problems[0] == f"override {typed}: malformed, expected dotted.key=VALUE"
