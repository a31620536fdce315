"""The generic SSP master: an FMU that knows nothing of drillsim takes part in a system beside
the drilling FMUs, the stepping order comes from the connection graph, every output is
recorded by instance.variable, and a system file that cannot run is refused on load naming what
is wrong."""

import csv
import math
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from drillsim.cosim import coordinator as co  # noqa: E402
from drillsim.cosim.master import Master, stepping_order, split_parameters  # noqa: E402
from drillsim.cosim.ssp import SSD_NS, SSV_NS, SystemFileError, read_system  # noqa: E402
from drillsim.cosim.system import write_ssd  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402
from cosim_helpers import build_foreign_fmu  # noqa: E402

OFFSET = -3000.0  # N·m: the foreign controller's brake control torque offset

# A brake controller written with pythonfmu alone: no drillsim import anywhere in it.
FOREIGN_SCRIPT = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


    class BrakeOffset(Fmi2Slave):
        """Holds a brake control torque offset; counts its steps."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.offset = 0.0
            self.control_torque_offset = 0.0
            self.steps = 0
            self.register_variable(Real("offset", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
            self.register_variable(Real("control_torque_offset", causality=Fmi2Causality.output))
            self.register_variable(Integer("steps", causality=Fmi2Causality.output,
                                           variability=Fmi2Variability.discrete))

        def exit_initialization_mode(self):
            self.control_torque_offset = self.offset

        def do_step(self, current_time, step_size):
            self.control_torque_offset = self.offset
            self.steps += 1
            return True
''')


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("master")
    for name in ("StringHydraulics", "Pdm", "Bit", "Drawworks"):
        build_fmu.build(name, out)
    build_foreign_fmu(out, "BrakeOffset", FOREIGN_SCRIPT)
    return out


def _add_component(ssd, name, source, connections, parameters=None):
    """The SSD with one more component (its connectors untyped, as many tools write them) and
    connections [(a, av, b, bv)] added."""
    ET.register_namespace("ssd", SSD_NS)
    ET.register_namespace("ssv", SSV_NS)
    tree = ET.parse(ssd)
    system = tree.getroot().find(f"{{{SSD_NS}}}System")
    elements = system.find(f"{{{SSD_NS}}}Elements")
    comp = ET.SubElement(elements, f"{{{SSD_NS}}}Component", {"name": name, "source": source,
                                                              "type": "application/x-fmu-sharedlibrary"})
    if parameters:
        bindings = ET.SubElement(comp, f"{{{SSD_NS}}}ParameterBindings")
        values = ET.SubElement(ET.SubElement(bindings, f"{{{SSD_NS}}}ParameterBinding"), f"{{{SSD_NS}}}ParameterValues")
        params = ET.SubElement(ET.SubElement(values, f"{{{SSV_NS}}}ParameterSet", {"version": "1.0", "name": "p"}),
                               f"{{{SSV_NS}}}Parameters")
        for k, v in parameters.items():
            p = ET.SubElement(params, f"{{{SSV_NS}}}Parameter", {"name": k})
            ET.SubElement(p, f"{{{SSV_NS}}}Real", {"value": repr(v)})
    conns = system.find(f"{{{SSD_NS}}}Connections")
    for a, av, b, bv in connections:
        ET.SubElement(conns, f"{{{SSD_NS}}}Connection", {"startElement": a, "startConnector": av,
                                                         "endElement": b, "endConnector": bv})
    tree.write(ssd, xml_declaration=True, encoding="UTF-8")
    return ssd


@pytest.fixture(scope="module")
def foreign_system(fmus):
    ssd = write_ssd(fmus / "with_foreign.ssd", scenario="paper", fmu_folder=".")
    return _add_component(ssd, "controller", "BrakeOffset.fmu",
                          [("controller", "control_torque_offset", "drawworks", "control_torque_offset")],
                          parameters={"offset": OFFSET})


def test_stepping_order_is_the_connection_graph_sources_first():
    names = ["string", "drawworks", "pdm", "bit", "controller", "logger"]
    connections = [("string", "x", "drawworks", "x"), ("drawworks", "y", "string", "y"),
                   ("string", "p", "pdm", "p"), ("pdm", "q", "bit", "q"), ("bit", "r", "string", "r"),
                   ("controller", "u", "drawworks", "u"), ("bit", "w", "logger", "w")]
    groups = stepping_order(names, connections)
    # the controller drives the loop and is driven by nothing: first; the logger last
    assert groups == [["controller"], ["string", "drawworks", "pdm", "bit"], ["logger"]]


def test_a_foreign_fmu_drives_a_drilling_fmus_input(foreign_system, tmp_path):
    """The brake controller's constant offset ΔB reaches the drawworks every step: its brake
    torque follows T_w dB_w/dt + B_w = B_0 + ΔB, which the drawworks' Heun step of the exact
    update solves as B_n = B_0 + ΔB (1 − r^n), r = (1 + e²)/2, e = exp(−Δt/T_w) — held here to
    round-off. The controller's outputs are recorded by instance.variable beside every drilling
    output, and it is stepped first (it drives the drilling loop and nothing drives it)."""
    rows, recorded = [], []

    class Sink:
        def columns(self, names):
            self.names = names

        def write(self, chunk):
            recorded.extend(chunk)
    sink = Sink()
    h = 1.0 / 600.0
    summary = co.cosimulate(foreign_system, t_end=200 * h, step=h, output_interval=20 * h,
                            parameters={"drawworks.follow_scenario_schedules": False},
                            on_rows=rows.extend, on_outputs=sink)
    assert summary["stepping_order"][0] == "controller"
    assert summary["instances"]["controller"] == "BrakeOffset"
    col = {n: i for i, n in enumerate(sink.names)}
    assert {"controller.control_torque_offset", "controller.steps", "drawworks.brake_torque",
            "string.hook_load", "bit.wob"} <= set(col)
    rec = np.array(recorded)
    assert np.all(rec[:, col["controller.control_torque_offset"]] == OFFSET)
    assert list(rec[:, col["controller.steps"]]) == [20 * k for k in range(len(rec))]
    sc = load_scenario("paper")
    tw = sc["drawworks"]["brake_time_constant"]
    brake = rec[:, col["drawworks.brake_torque"]]
    b0 = brake[0]
    r = 0.5 * (1.0 + math.exp(-2.0 * h / tw))
    n = np.round(rec[:, 0] / h)
    expected = b0 + OFFSET * (1.0 - r ** n)
    assert np.max(np.abs(brake - expected)) <= 1e-9 * abs(b0)
    assert abs(brake[-1] - b0) > 0.1 * abs(OFFSET)  # it really moved (T_w = 2 s, 1/3 s run)
    # less brake: the drum lets the string down faster than the bit drills (the bit does not
    # feel it yet: the axial wave takes 0.6 s to reach it)
    rows = np.array(rows)
    print(f"SRP {rows[0, 2]:.4f} -> {rows[-1, 2]:.4f} m/h, WOB {rows[0, 4]:.6f} -> {rows[-1, 4]:.6f} kN")
    assert rows[-1, 2] > 1.3 * rows[0, 2]  # measured 64.2 -> 94.9 m/h
    assert abs(rows[-1, 4] - rows[0, 4]) < 1e-6 * rows[0, 4]


def test_parameters_by_component_path_reach_one_instance_only(foreign_system):
    master = Master(foreign_system, parameters={"controller.offset": 123.0, "drawworks.follow_scenario_schedules": False})
    try:
        got = master.instances["controller"].get_typed(0.0, ["offset"])
        assert got == {"offset": 123.0}
        assert master.instances["drawworks"].get_typed(0.0, ["follow_scenario_schedules"]) == {
            "follow_scenario_schedules": False}
        assert master.instances["bit"].get_typed(0.0, ["follow_scenario_schedules"]) == {
            "follow_scenario_schedules": True}
    finally:
        master.free()


def test_a_bare_parameter_no_instance_declares_is_refused(foreign_system):
    master_instances = {}  # split_parameters needs only names and value references
    with pytest.raises(co.CosimError, match="'bit.nonsense': no component declares it"):
        class Fake:
            vr = {"offset": 1}
        master_instances["controller"] = Fake()
        split_parameters({"bit.nonsense": 1.0}, master_instances)


def test_an_ssp_archive_runs_like_its_ssd(fmus, foreign_system, tmp_path):
    ssp = tmp_path / "foreign.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        text = Path(foreign_system).read_text()
        z.writestr("SystemStructure.ssd", text.replace('source="', 'source="resources/'))
        for f in ("StringHydraulics", "Pdm", "Bit", "Drawworks", "BrakeOffset"):
            z.write(fmus / f"{f}.fmu", f"resources/{f}.fmu")
    desc = read_system(ssp)
    unpacked = desc.archive_dir
    assert (unpacked / "resources" / "BrakeOffset.fmu").is_file()
    desc.close()
    assert not unpacked.exists()
    a, b = [], []
    h = 1.0 / 600.0
    co.cosimulate(ssp, t_end=30 * h, step=h, on_rows=a.extend)
    co.cosimulate(foreign_system, t_end=30 * h, step=h, on_rows=b.extend)
    assert np.array_equal(np.array(a), np.array(b))


def _broken(fmus, tmp_path, edit):
    ssd = write_ssd(tmp_path / "broken.ssd", scenario="paper", fmu_folder=str(fmus))
    tree = ET.parse(ssd)
    edit(tree.getroot())
    tree.write(ssd, xml_declaration=True, encoding="UTF-8")
    return ssd


def _connections(root):
    return root.find(f"{{{SSD_NS}}}System").find(f"{{{SSD_NS}}}Connections")


def _connect(root, a, av, b, bv):
    ET.SubElement(_connections(root), f"{{{SSD_NS}}}Connection",
                  {"startElement": a, "startConnector": av, "endElement": b, "endConnector": bv})


@pytest.mark.parametrize("edit,message", [
    (lambda r: _connect(r, "autodriller", "control_torque_offset", "drawworks", "control_torque_offset"),
     r"connection autodriller\.control_torque_offset → drawworks\.control_torque_offset: its start names no "
     r"component 'autodriller'"),
    (lambda r: _connect(r, "string", "hook_lode", "drawworks", "control_torque_offset"),
     r"connection string\.hook_lode → drawworks\.control_torque_offset: string \(StringHydraulics\) has no "
     r"variable 'hook_lode'"),
    (lambda r: _connect(r, "string", "hook_load", "drawworks", "control_torque_offset"),
     r"connection string\.hook_load → drawworks\.control_torque_offset: units differ \(string\.hook_load in N, "
     r"drawworks\.control_torque_offset in N\.m\)"),
    (lambda r: _connect(r, "drawworks", "control_torque_offset", "string", "hook_load"),
     r"drawworks\.control_torque_offset is 'input', not an output"),
    (lambda r: _connect(r, "drawworks", "surface_velocity", "string", "surface_velocity"),
     r"string\.surface_velocity is already driven by drawworks\.surface_velocity"),
])
def test_a_system_that_cannot_run_is_refused_on_load_naming_both_ends(fmus, tmp_path, edit, message):
    ssd = _broken(fmus, tmp_path, edit)
    with pytest.raises(SystemFileError, match=message):
        Master(ssd)


def test_a_missing_fmu_file_is_refused_naming_it(fmus, tmp_path):
    def edit(root):
        comp = root.find(f"{{{SSD_NS}}}System").find(f"{{{SSD_NS}}}Elements")[0]
        comp.set("source", "nowhere/StringHydraulics.fmu")
    ssd = _broken(fmus, tmp_path, edit)
    with pytest.raises(SystemFileError, match=r"component 'string': FMU file 'nowhere/StringHydraulics\.fmu' not found"):
        read_system(ssd)


def test_cli_runs_a_system_file_and_refuses_a_broken_one(foreign_system, fmus, tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "drillsim.cli", "cosim", "--system", str(foreign_system),
                           "--t-end", "0.05", "--out", str(out), "--no-plot"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with open(out / "outputs.csv") as f:
        header = next(csv.reader(f))
    assert header[0] == "time" and "controller.control_torque_offset" in header and "string.hook_load" in header
    assert (out / "results.csv").is_file()
    broken = _broken(fmus, tmp_path, lambda r: _connect(r, "string", "hook_load", "drawworks",
                                                        "control_torque_offset"))
    done = subprocess.run([sys.executable, "-m", "drillsim.cli", "cosim", "--system", str(broken),
                           "--t-end", "0.05", "--out", str(tmp_path / "no")], capture_output=True, text=True)
    assert done.returncode == 2
    assert "units differ (string.hook_load in N, drawworks.control_torque_offset in N.m)" in done.stderr


def test_connections_are_matched_by_port_name():
    """The four-FMU system's 118 connections come from the units' declarations alone: every
    input a partner outputs under the same name, each a Heun-stage value or its twin, but the
    motor's stamp of the step its answers are of (motor_time)."""
    from drillsim.cosim.system import COMPONENTS, CONNECTIONS, connections_by_port_name
    from drillsim.cosim.subsystems import UNITS
    assert len(CONNECTIONS) == 118 and len(set(CONNECTIONS)) == 118
    assert all(av == bv for _a, av, _b, bv in CONNECTIONS)
    twins = {(a, av) for a, av, _b, _bv in CONNECTIONS}
    assert ("pdm", "motor_time", "bit", "motor_time") in CONNECTIONS
    for a, av, b, bv in CONNECTIONS:
        if av in UNITS[COMPONENTS[a]].STAMPS:
            continue
        base = av.removesuffix("_predicted").removesuffix("_predictor")
        twin = av if base != av else av + ("_predicted" if a == "string" else "_predictor")
        assert (a, base) in twins and (a, twin) in twins, av
    unconnected = {(b, v.name) for b, m in COMPONENTS.items() for v in UNITS[m].VARIABLES
                   if v.causality == "input"} - {(b, bv) for _a, _av, b, bv in CONNECTIONS}
    # and the top drive's speed law, which only a TopDrive gives (the controlled system)
    top_drive = {("string", n + sfx) for n in ("top_drive_speed", "top_drive_speed_slope", "top_drive_speed_invariant")
                 for sfx in ("", "_predictor")}
    assert unconnected == {("string", "pump_rate"), ("string", "back_pressure"), ("string", "rotary_speed"),
                           ("drawworks", "control_torque_offset"), ("bit", "intrinsic_energy")} | top_drive
    with pytest.raises(ValueError, match="bit_speed: output by pdm and twin"):
        connections_by_port_name({"pdm": UNITS["Pdm"], "twin": UNITS["Pdm"], "bit": UNITS["Bit"]})
