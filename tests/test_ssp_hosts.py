"""What other importers need of the SSP system and the FMUs: the communication step stated where
OMSimulator and libcosim read it, a run selected without a String parameter, any positive
communication step (OMSimulator's 1 ms default, its last 1e-14 s sliver), and an FMU that says
when no parameter reached it."""

import sys
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy import read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from drillsim.compare import KEY_OUTPUTS, _rows, differences  # noqa: E402
from drillsim.cosim.coordinator import RESULT_INPUTS, RESULT_SOURCES, cosimulate  # noqa: E402
from drillsim.cosim.system import OMS_NS, OSP_NS, SSD_NS, SSV_NS, read_ssd, write_ssd  # noqa: E402
from drillsim.cosim.units import SCENARIO_NUMBERS  # noqa: E402
from drillsim.monolithic import Simulation  # noqa: E402
from drillsim.results import RESULT_COLUMNS  # noqa: E402
from drillsim.scenario import load_scenario, shipped_scenarios  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

SUBSYSTEMS = ("StringHydraulics", "Pdm", "Bit", "Drawworks")


@pytest.fixture(scope="module")
def subsystem_models(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp_models")
    for name in SUBSYSTEMS:
        build_fmu.build(name, out)
    return out


def test_every_shipped_scenario_has_a_number():
    assert sorted(SCENARIO_NUMBERS) == shipped_scenarios()


def test_ssd_states_the_step_where_omsimulator_and_libcosim_read_it(tmp_path):
    ssd = write_ssd(tmp_path / "s.ssd", scenario="fig9", fmu_folder=".")
    root = ET.parse(ssd).getroot()
    ns = {"ssd": SSD_NS, "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon", "oms": OMS_NS, "osp": OSP_NS}
    oms = root.find("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/oms:Annotations/"
                    "oms:SimulationInformation/oms:FixedStepMaster", ns)
    osp = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']/"
                    "osp:Algorithm/osp:FixedStepAlgorithm", ns)
    dt = Simulation(load_scenario("fig9")).dt
    assert float(oms.get("stepSize")) == dt and float(osp.get("baseStepSize")) == dt
    text = ssd.read_text()  # both engines match the prefixes literally
    assert "<oms:FixedStepMaster" in text and "<osp:FixedStepAlgorithm" in text
    assert float(ET.parse(write_ssd(tmp_path / "t.ssd", step=0.01)).getroot().find(
        "ssd:System/ssd:Annotations/ssc:Annotation/oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster",
        ns).get("stepSize")) == 0.01


def _without_string_bindings(ssd, out):
    tree = ET.parse(ssd)
    ns = {"ssv": SSV_NS}
    removed = 0
    for params in tree.getroot().iter(f"{{{SSV_NS}}}Parameters"):
        for p in list(params):
            if p.find("ssv:String", ns) is not None:
                params.remove(p)
                removed += 1
    tree.write(out, xml_declaration=True, encoding="UTF-8")
    return removed


def _libcosim_run(ssd, steps):
    """fig9 in libcosim with the step its annotation gives; rows of RESULT_COLUMNS."""
    libcosim = pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimObserver import CosimObserver

    execution = libcosim.CosimExecution.from_ssp_file(ssp_path=str(ssd))  # no step given: the SSD's
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for n, i in index.items()}
    rows = []
    for _ in range(steps // 6):
        assert execution.step(step_count=6)
        row = []
        for column in RESULT_COLUMNS[1:]:
            inst, var, scale = RESULT_SOURCES[column] if column in RESULT_SOURCES else RESULT_INPUTS[column]
            row.append(observer.last_real_values(index[inst], [refs[inst][var]])[0] * scale)
        rows.append(row)
    return np.array(rows)


def test_ssd_without_string_bindings_runs_fig9(subsystem_models, tmp_path):
    """The standalone SSD with its String binding removed (as OMSimulator, which passes none,
    sees it) selects fig9 through scenario_number and the Real bindings: libcosim, stepping at
    the SSD's annotated step, gives the same numbers as with the String, and fig9's hardening at
    1 s shows (the paper's case holds its steady WOB of 37 kN)."""
    with_string = write_ssd(subsystem_models / "fig9.ssd", scenario="fig9", fmu_folder=".", standalone=True)
    _c, _conn, bound = read_ssd(with_string)
    assert bound["bit"]["scenario"] == "fig9" and bound["bit"]["scenario_number"] == 2
    assert bound["bit"]["bit.wob_initial"] == 37e3
    without = subsystem_models / "fig9_no_string.ssd"
    assert _without_string_bindings(with_string, without) == 4
    assert all("scenario" not in values for values in read_ssd(without)[2].values())
    steps = 780  # 1.3 s
    a = _libcosim_run(with_string, steps)
    b = _libcosim_run(without, steps)
    assert np.array_equal(a, b)
    wob = RESULT_COLUMNS[1:].index("wob_kN")
    assert abs(a[0, wob] - 37.0) < 1e-6 and abs(a[-1, wob] - 37.0) > 1.0


def test_fmu_without_parameters_says_so(subsystem_models, capfd):
    import shutil

    for set_one in (False, True):
        md = read_model_description(str(subsystem_models / "Bit.fmu"))
        unzip = fmpy.extract(str(subsystem_models / "Bit.fmu"))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="Bit", instanceName="bit_params")
        try:
            fmu.instantiate(loggingOn=True)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            if set_one:
                vr = {v.name: v.valueReference for v in md.modelVariables}
                fmu.setInteger([vr["scenario_number"]], [2])
                assert fmu.getString([vr["scenario"]]) == [b"fig9"]
            fmu.exitInitializationMode()
            out = capfd.readouterr().out
            said = "no parameter was set: running the default scenario 'paper'" in out
            assert said != set_one, out
            fmu.terminate()
        finally:
            fmu.freeInstance()
            shutil.rmtree(unzip, ignore_errors=True)


@pytest.mark.parametrize("name", SUBSYSTEMS)
def test_any_positive_communication_step_is_taken(subsystem_models, name):
    """1 ms (shorter than the solver step), 0.01 s (six of them), 2.5 solver steps and a last
    sliver of 1e-14 s: every step is taken and the outputs stay finite."""
    import math
    import shutil

    md = read_model_description(str(subsystem_models / f"{name}.fmu"))
    unzip = fmpy.extract(str(subsystem_models / f"{name}.fmu"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=name, instanceName=f"{name}_steps")
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    dt = float(md.defaultExperiment.stepSize)
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t = 0.0
        for h in (1e-3, 1e-3, 0.01, 2.5 * dt, 1e-14):
            fmu.doStep(t, h)  # raises on fmi2Discard
            t += h
            assert all(math.isfinite(x) for x in fmu.getReal(outs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


def test_fig9_at_1ms_gauss_seidel_is_within_the_models_own_step_change(subsystem_models):
    """fig9 over 2 s, Gauss-Seidel at a 1 ms communication step (0.6 of the solver step: each FMU
    takes one shorter step): finite, and for every key output its nRMS against the monolithic
    run at the same 1 ms step is below the monolithic run's own change from the solver step to
    1 ms."""
    sc = load_scenario("fig9")
    t_end = 2.0
    mono = _rows(Simulation(sc), t_end)
    mono_1ms = _rows(Simulation(sc, dt=1e-3), t_end)
    own_change = differences(mono, mono_1ms)
    ssd = write_ssd(subsystem_models / "fig9_1ms.ssd", scenario="fig9", fmu_folder=".", step=1e-3)
    rows = []
    cosimulate(ssd, scenario="fig9", t_end=t_end, step=1e-3, algorithm="gauss-seidel", on_rows=rows.extend)
    rows = np.array(rows)
    assert np.all(np.isfinite(rows)) and abs(rows[-1, 0] - t_end) < 1e-9
    got = differences(mono_1ms, rows)
    for key in KEY_OUTPUTS:
        print(f"{key}: co-simulated at 1 ms {got[key]['nrms']:.2e}, monolithic 1/600 s -> 1 ms "
              f"{own_change[key]['nrms']:.2e}")
        assert got[key]["nrms"] <= own_change[key]["nrms"], key


def test_fmus_predicting_their_lagged_inputs_equal_the_coordinators_extrapolation(subsystem_models):
    """Gauss-Seidel as a plain master (no extrapolation) over FMUs with predict_lagged_inputs
    gives the coordinator's linear extrapolation bit for bit: the FMUs carry it (fig9 to 1.2 s,
    past the hardening)."""
    ssd = write_ssd(subsystem_models / "fig9_plain.ssd", scenario="fig9", fmu_folder=".")
    runs = {}
    for extrapolation, predict in (("linear", False), ("none", True), ("none", False)):
        rows = []
        cosimulate(ssd, scenario="fig9", t_end=1.2, algorithm="gauss-seidel", extrapolation=extrapolation,
                   parameters={"predict_lagged_inputs": predict}, on_rows=rows.extend)
        runs[extrapolation, predict] = np.array(rows)
    assert np.array_equal(runs["linear", False], runs["none", True])
    assert not np.array_equal(runs["none", False], runs["none", True])


def test_plain_masters_with_predicting_fmus(subsystem_models):
    """fig9 over 2 s at the solver step, masters that only wire outputs to inputs (no
    extrapolation, no rollback), median nRMS of the eight key outputs against the monolithic
    run: with predict_lagged_inputs Gauss-Seidel is within 0.01 (0.0055; 0.057 without), and so is
    Jacobi (0.0094; 0.18 without), whose partners' laws and motor answers then come a step late: the
    partners hand over their laws for the step that follows, the bit closes its torque law on the
    motor's law in the bit torque, the string takes the drum's and motor's next laws and the bit's at
    the next rock."""
    from drillsim.compare import monolithic_rows

    ssd = write_ssd(subsystem_models / "fig9_plain.ssd", scenario="fig9", fmu_folder=".")
    mono = monolithic_rows(load_scenario("fig9"), 2.0)[0]
    median = {}
    for algorithm in ("gauss-seidel", "jacobi"):
        for predict in (False, True):
            rows = []
            cosimulate(ssd, scenario="fig9", t_end=2.0, algorithm=algorithm, extrapolation="none",
                       parameters={"predict_lagged_inputs": predict}, on_rows=rows.extend)
            d = differences(mono, np.array(rows))
            median[algorithm, predict] = float(np.median([d[k]["nrms"] for k in KEY_OUTPUTS]))
    print(median)
    assert median["gauss-seidel", True] <= 0.01 < median["gauss-seidel", False]
    assert median["jacobi", True] <= 0.01 < 0.1 < median["jacobi", False]


def _without_connections(ssd, path, keep):
    """A copy of the SSD at path without the connections whose end connector `keep` refuses."""
    tree = ET.parse(ssd)
    for parent in tree.iter():
        for c in [c for c in parent if c.tag.endswith("Connection") and not keep(c.get("endConnector"))]:
            parent.remove(c)
    tree.write(path)
    return path


@pytest.mark.parametrize("dropped", ["every law for the step that follows", "bit_torque_after_next"])
def test_a_plain_jacobi_master_without_the_next_step_laws_falls_back_to_extrapolating(subsystem_models,
                                                                                          dropped):
    """A hand-made system that does not wire the partners' laws for the step that follows: the
    FMUs that would take them keep their start values, which are never taken for a law — each
    falls back to extrapolating what it received (the accuracy of before those laws, 0.018), not
    to a silently wrong answer."""
    from drillsim.compare import monolithic_rows

    ssd = write_ssd(subsystem_models / "fig9_plain.ssd", scenario="fig9", fmu_folder=".")
    if dropped == "every law for the step that follows":
        # bit_torque_next is of another kind: the bit's law at the next rock, which every
        # algorithm's Pdm takes (docs/cosimulation.md)
        keep = lambda name: "_next" not in name or name.startswith("bit_torque_next")   # noqa: E731
    else:
        keep = lambda name: not name.startswith(dropped)   # noqa: E731
    cut = _without_connections(ssd, subsystem_models / "fig9_plain_cut.ssd", keep)
    mono = monolithic_rows(load_scenario("fig9"), 2.0)[0]
    rows = []
    cosimulate(str(cut), scenario="fig9", t_end=2.0, algorithm="jacobi", extrapolation="none",
               parameters={"predict_lagged_inputs": True}, on_rows=rows.extend)
    d = differences(mono, np.array(rows))
    median = float(np.median([d[k]["nrms"] for k in KEY_OUTPUTS]))
    print(dropped, median)
    assert median <= 0.02


def test_input_derivatives_extrapolate_the_predicted_twin(subsystem_models):
    """canInterpolateInputs: a first derivative set on the string's wave at the step's start
    (fmi2SetRealInputDerivatives) gives the step what setting that wave's `_predicted` twin to
    value + h · derivative gives; a non-finite derivative is an fmi2Error."""
    import math
    import shutil

    from fmpy.fmi1 import FMICallException

    path = subsystem_models / "Bit.fmu"
    md = read_model_description(str(path))
    assert md.coSimulation.canInterpolateInputs
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    dt = float(md.defaultExperiment.stepSize)
    made = []
    try:
        results = []
        for through_derivatives in (True, False):
            unzip = fmpy.extract(str(path))
            made.append(unzip)
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="Bit",
                            instanceName=f"bit_derivatives_{through_derivatives}")
            made.append(fmu)
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            ca = fmu.getReal([vr["axial_invariant"]])[0]
            rate = -2e6  # N/s: the wave unloading the bit
            row = []
            for k in range(3):
                fmu.setReal([vr["axial_invariant"]], [ca + k * dt * rate])
                if through_derivatives:
                    fmu.setRealInputDerivatives([vr["axial_invariant"], vr["axial_impedance"]], [1, 1], [rate, 0.0])
                else:
                    fmu.setReal([vr["axial_invariant_predicted"]], [ca + k * dt * rate + dt * rate])
                fmu.doStep(k * dt, dt)
                row.append(fmu.getReal(outs))
            results.append(row)
            if through_derivatives:
                with pytest.raises(FMICallException) as err:
                    fmu.setRealInputDerivatives([vr["axial_invariant"]], [1], [math.nan])
                assert err.value.status == 3
        assert results[0] == results[1]
        assert results[0][2] != results[0][0]  # the wave's change reached the outputs
    finally:
        for x in made:
            if isinstance(x, FMU2Slave):
                x.freeInstance()
            else:
                shutil.rmtree(x, ignore_errors=True)
