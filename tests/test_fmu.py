"""The FMUs: build, validate, simulate with fmpy (API and command line), agree with the shared
solver, roll back and serialise state, refuse bad input without taking the process down."""

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from drillsim.cosim.subsystems import UNITS  # noqa: E402
from drillsim.monolithic import Simulation  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402
from drillsim.solver import layout as L  # noqa: E402
from drillsim.physics.drawworks import brake_torque_update, drum_velocity_implicit  # noqa: E402
from drillsim.solver.boundary import bit_on_bottom, bit_response  # noqa: E402
from drillsim.solver.ports import string_alone_ports  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

FMPY_CLI = str(Path(sys.executable).parent / "fmpy")

# one ulp at 1: a comparison that measures exactly 0 (the same code on the same numbers, read back
# exactly: fmpy's CSV and the C host print every digit) is held at 2 ulps, twice the floor
EPS = np.finfo(float).eps


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    return {name: build_fmu.build(name, out) for name in build_fmu.FMU_NAMES}


@pytest.mark.parametrize("name", build_fmu.FMU_NAMES)
def test_fmu_validates(models, name):
    problems = validate_fmu(str(models[name]))
    assert problems == [], problems


@pytest.mark.parametrize("name", build_fmu.FMU_NAMES)
def test_model_variables_are_those_kept_on_record(models, name):
    """Every FMU's variables — name, type, causality, variability, unit, display unit, in
    modelDescription order — as tests/data/model_variables.json keeps them (written from the
    FMUs built before the subsystem declarations were reorganised, then with the parameters
    scenario_number and predict_lagged_inputs, the motor's stamp motor_time, the Autodriller FMU and
    the monolithic system's autodriller parameters added, then the TopDrive FMU, the string's top
    torsional waves, its top_drive_partner parameter and top_drive_speed velocity-law inputs, and the
    monolithic system's top-drive parameters and top_drive_speed / top_drive_motor_torque outputs, then the
    partners' laws for the step that follows (the `_next` outputs of Drawworks, Pdm and Bit, the motor's
    law in the bit torque, the bit's torque at the rock after next, and the string's and the bit's inputs
    of them)): a change
    of an FMU's interface shows here and must be made on purpose, in that file too."""
    import json
    kept = json.loads((Path(__file__).parent / "data" / "model_variables.json").read_text())[name]
    md = read_model_description(str(models[name]))
    now = [[v.name, v.type, v.causality, v.variability,
            v.unit or (v.declaredType.unit if v.declaredType else None), v.displayUnit]
           for v in md.modelVariables]
    assert now == kept


@pytest.mark.parametrize("name", build_fmu.FMU_NAMES)
def test_model_description_is_complete(models, name):
    md = read_model_description(str(models[name]))
    assert md.coSimulation.modelIdentifier == name
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    de = md.defaultExperiment
    assert float(de.startTime) == 0.0 and float(de.stopTime) == 60.0
    assert abs(float(de.stepSize) - 1.0 / 600.0) <= 2 * EPS / 600.0  # measured 0
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"
            assert v.unit in units
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    calculated = [v for v in md.modelVariables if v.causality == "calculatedParameter"]
    assert [v.name for v in calculated] == ["solver_step"]
    assert len(md.outputs) == len(outputs)
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs + calculated}
    assert {v.name for v in md.modelVariables} >= {"scenario", "bit.wob_initial", "mud.sound_speed"}


@pytest.mark.parametrize("name", build_fmu.FMU_NAMES)
def test_model_structure_declares_true_dependencies(models, name):
    """Every output is computed in doStep, so none depends directly on an input: each is listed
    with dependencies="" (no dependencies attribute would mean every input). At initialisation
    outputs and the solver step depend on the parameters alone."""
    md = read_model_description(str(models[name]))
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    for u in md.outputs:
        assert u.dependencies == [], u.variable.name
    parameters = [v.name for v in md.modelVariables if v.causality == "parameter"]
    for u in md.initialUnknowns:
        assert [v.name for v in u.dependencies] == parameters, u.variable.name
        assert u.dependenciesKind == ["dependent"] * len(parameters)


def _cli_simulate(path, tmp_path, *extra):
    out = tmp_path / f"{Path(path).stem}.csv"
    proc = subprocess.run([FMPY_CLI, "simulate", str(path), "--output-file", str(out), *extra],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return np.genfromtxt(out, delimiter=",", names=True)


@pytest.mark.parametrize("name", ["StringHydraulics", "DrillingSystem"])
def test_cli_simulate_holds_steady_state(models, tmp_path, name):
    """`fmpy simulate` with defaults (the paper's case, no input set) for 2 s: every output
    stays at its steady value within 3e-10 relative (measured ≤ 2.9e-11; 10x that)."""
    data = _cli_simulate(models[name], tmp_path, "--stop-time", "2")
    assert abs(data["time"][-1] - 2.0) <= 2 * EPS * 2.0  # measured 0
    for col in data.dtype.names[1:]:
        x = data[col]
        if col == "bit_depth":  # steady drilling: the bit advances at the steady ROP
            x = x - data["rop"][0] * data["time"]
        scale = max(abs(x[0]), 1e-12)
        assert np.max(np.abs(x - x[0])) <= 3e-10 * scale, col  # measured ≤ 2.9e-11; 10x


def test_drilling_system_fmu_matches_monolithic_run(models):
    """DrillingSystem.fmu on fig9 (through the hardening at 1 s) equals the monolithic run of
    `drillsim run fig9` on every shared output: the same solver, measured identical; 2 ulps of
    each output's largest value."""
    sim = Simulation(load_scenario("fig9"))
    rows = sim.advance(int(round(3.0 / sim.dt)))
    result = simulate_fmu(str(models["DrillingSystem"]), start_values={"scenario": "fig9"},
                          stop_time=3.0, output_interval=sim.dt * sim.model.out_every)
    pairs = {"rop": L.D_ROP, "srp": L.D_SRP, "hook_load": L.D_HOOK, "wob": L.D_WOB,
             "bit_speed": L.D_BIT_SPEED, "stator_speed": L.D_STATOR, "tob": L.D_TOB,
             "motor_flow_rel": L.D_QREL, "pdm_pressure_drop": L.D_PDM_DP,
             "standpipe_pressure": L.D_SPP, "bottomhole_pressure": L.D_BHP,
             "surface_torque": L.D_SURF_TORQUE}
    times = rows[:, 0]
    fmu_t = result["time"]
    for name, d in pairs.items():
        expected = rows[:, 1 + d]
        idx = [int(np.argmin(np.abs(fmu_t - t))) for t in times]
        got = result[name][idx]
        scale = np.max(np.abs(expected))
        assert np.max(np.abs(got - expected)) <= 2 * EPS * scale, name
    assert np.ptp(rows[:, 1 + L.D_ROP]) > 1e-3  # the disturbance is in the compared span


def _write_inputs(path, times, columns):
    names = ["time", *columns]
    with open(path, "w") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for i, t in enumerate(times):
            f.write(",".join(repr(float(x)) for x in [t, *(columns[c][i] for c in columns)]) + "\n")


def test_drawworks_fmu_equals_shared_drum_law(models, tmp_path):
    """The Drawworks FMU through fmpy's command line is the solver's Heun step of the drum: a
    backward-Euler predictor against the waves at t, a corrector from it against the waves of
    the string's predicted state, the state moving to the mean of start and corrector."""
    unit = UNITS["Drawworks"]()
    dt = unit.dt
    n = 60
    t = np.arange(n + 1) * dt
    c0 = unit.get("top_axial_invariant")
    z = unit.get("top_axial_impedance")
    inv = c0 + 2e4 * np.sin(2 * np.pi * t / 0.05)
    predicted = c0 + 2e4 * np.sin(2 * np.pi * (t + dt) / 0.05)
    inputs = tmp_path / "drawworks_in.csv"
    _write_inputs(inputs, t, {"top_axial_invariant": inv, "top_axial_impedance": np.full_like(t, z),
                              "top_axial_invariant_predicted": predicted,
                              "top_axial_impedance_predicted": np.full_like(t, z)})
    data = _cli_simulate(models["Drawworks"], tmp_path, "--stop-time", repr(n * dt), "--input-file", str(inputs))
    params = unit.steady.model.params
    u, brake = unit.get("surface_velocity"), unit.get("brake_torque")
    base = unit.get("brake_torque")

    def drum_step(invariant, u_old, brake_old):  # eqs. 28 and 30 over one stage
        return (drum_velocity_implicit(u_old, dt, invariant, z, brake_old, params[L.P_BA], params[L.P_JW],
                                       params[L.P_RW]),
                brake_torque_update(brake_old, base, params[L.P_TW], dt))
    for k in range(n):
        u1, brake1 = drum_step(inv[k], u, brake)
        u2, brake2 = drum_step(predicted[k], u1, brake1)
        u, brake = 0.5 * (u + u2), 0.5 * (brake + brake2)
        row = int(np.argmin(np.abs(data["time"] - t[k + 1])))
        # velocities measured ≤ 3.3e-14 of max(|u|, 1 mm/s), the hook load 1.1e-16 (half an ulp);
        # 10x each. The brake torque measured 0: 2 ulps
        assert abs(data["surface_velocity_predictor"][row] - u1) <= 4e-13 * max(abs(u1), 1e-3)
        assert abs(data["surface_velocity"][row] - u2) <= 4e-13 * max(abs(u2), 1e-3)
        assert abs(data["hook_load"][row] - (predicted[k] - z * u2)) <= 1.2e-15 * abs(predicted[k])
        assert abs(data["brake_torque"][row] - brake) <= 2 * EPS * abs(brake)
    assert np.ptp(data["surface_velocity"]) > 0.0


def test_bit_fmu_equals_shared_bit_law(models, tmp_path):
    """The Bit FMU is the solver's Heun step of the bit: each stage the bit law against its
    own axial wave and bit speed, from the depth the stage starts at; the depth moves to the
    mean of start and corrector."""
    unit = UNITS["Bit"]()
    dt = unit.dt
    n = 60
    t = np.arange(n + 1) * dt
    ca = unit.get("axial_invariant") * (1.0 + 0.05 * np.sin(2 * np.pi * t / 0.04))
    ca_predicted = unit.get("axial_invariant") * (1.0 + 0.05 * np.sin(2 * np.pi * (t + dt) / 0.04))
    omega1 = unit.get("bit_speed") * (1.0 + 0.1 * np.cos(2 * np.pi * t / 0.03))
    omega2 = unit.get("bit_speed") * (1.0 + 0.1 * np.cos(2 * np.pi * (t + dt) / 0.03))
    za = unit.get("axial_impedance")
    inputs = tmp_path / "bit_in.csv"
    _write_inputs(inputs, t, {"axial_invariant": ca, "axial_impedance": np.full_like(t, za),
                              "axial_invariant_predicted": ca_predicted,
                              "axial_impedance_predicted": np.full_like(t, za),
                              "bit_speed_predictor": omega1, "bit_speed": omega2})
    data = _cli_simulate(models["Bit"], tmp_path, "--stop-time", repr(n * dt), "--input-file", str(inputs))
    params = unit.steady.model.params
    e = unit.steady.point["intrinsic_energy_Pa"]
    depth = hole = unit.get("bit_depth")
    ctx = np.zeros(L.N_CONTEXT)
    for k in range(n):
        ctx[L.K_CA], ctx[L.K_ZA] = ca[k], za
        on = bit_on_bottom(ctx, depth, hole, dt)
        _h, u1, _wob, tob1, _s = bit_response(omega1[k], False, on, ctx, e, params)
        depth1 = depth + dt * u1
        ctx[L.K_CA] = ca_predicted[k]
        on = bit_on_bottom(ctx, depth1, max(hole, depth1), dt)
        _h, u2, wob, tob, _s = bit_response(omega2[k], False, on, ctx, e, params)
        depth = 0.5 * (depth + depth1 + dt * u2)
        hole = max(hole, depth)
        row = int(np.argmin(np.abs(data["time"] - t[k + 1])))
        # the bit law's outputs measured identical (2 ulps); the depth 1.9e-15 (10x that)
        assert abs(data["bit_torque_predictor"][row] - tob1) <= 2 * EPS * abs(tob1)
        assert abs(data["bit_velocity_predictor"][row] - u1) <= 2 * EPS * abs(u1)
        assert abs(data["wob"][row] - wob) <= 2 * EPS * abs(wob)
        assert abs(data["tob"][row] - tob) <= 2 * EPS * abs(tob)
        assert abs(data["bit_velocity"][row] - u2) <= 2 * EPS * abs(u2)
        assert abs(data["bit_depth"][row] - depth) <= 2e-14 * depth


def test_pdm_fmu_equals_its_unit(models, tmp_path):
    """The Pdm FMU through fmpy's command line and the same unit called in-process (which calls
    rotor_solve and fluid_at_bit) give identical outputs for the same input history."""
    unit = UNITS["Pdm"]()
    unit.initialise()
    dt = unit.dt
    n = 60
    t = np.arange(n + 1) * dt
    ct = unit.get("torsional_invariant") + 300.0 * np.sin(2 * np.pi * t / 0.05)
    inputs = tmp_path / "pdm_in.csv"
    _write_inputs(inputs, t, {"torsional_invariant": ct})
    data = _cli_simulate(models["Pdm"], tmp_path, "--stop-time", repr(n * dt), "--input-file", str(inputs))
    for k in range(n):
        unit.set("torsional_invariant", ct[k])
        unit.step(t[k], dt)
        row = int(np.argmin(np.abs(data["time"] - t[k + 1])))
        for name in ("bit_speed", "motor_torque", "stator_speed", "motor_mass_flow"):
            # measured ≤ 3.2e-16 (1.4 ulps); 10x that
            assert abs(data[name][row] - unit.get(name)) <= 3.2e-15 * abs(unit.get(name)), name
    assert np.ptp(data["bit_speed"]) > 0.1


def test_string_fmu_equals_string_stepper(models, tmp_path):
    """StringHydraulics through fmpy with a bit-velocity history equals the shared stepper in
    string mode driven the same way."""
    sim = Simulation(load_scenario("paper"))
    sim.ports = string_alone_ports()
    dt = sim.dt
    n = 60
    t = np.arange(n + 1) * dt
    p = sim.steady.point
    ub = p["rop_m_per_s"] * (1.0 + 0.5 * np.sin(2 * np.pi * t / 0.05))
    inputs = tmp_path / "string_in.csv"
    _write_inputs(inputs, t, {"bit_velocity": ub, "bit_velocity_predictor": ub})
    data = _cli_simulate(models["StringHydraulics"], tmp_path, "--stop-time", repr(n * dt), "--input-file", str(inputs))
    ws = sim.ws
    ws.bvel[:] = 0.0
    ws.bvel[L.BV_TOP_U] = p["rop_m_per_s"]
    ws.bvel[L.BV_BOTTOM_W] = p["mass_flow_kg_s"]
    ws.bvel[L.BV_BOTTOM_OMEGA] = p["stator_speed_rad_s"]
    ws.bvel[L.N_BVEL_LAW:] = ws.bvel[:L.N_BVEL_LAW]
    for k in range(n):
        ws.bvel[L.BV_BOTTOM_U] = ws.bvel[L.N_BVEL_LAW + L.BV_BOTTOM_U] = ub[k]
        sim.advance(1, out_every=1)
        row = int(np.argmin(np.abs(data["time"] - t[k + 1])))
        # measured identical: 2 ulps
        assert abs(data["hook_load"][row] - ws.diag[L.D_HOOK]) <= 2 * EPS * abs(ws.diag[L.D_HOOK])
    assert np.ptp(data["axial_invariant"]) > 10.0


def _instance(path, name="inst"):
    """An initialised instance; fmpy's default logger prints the FMU's messages to stdout."""
    md = read_model_description(str(path))
    unzip = fmpy.extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate(loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr, unzip, md


@pytest.mark.parametrize("name", ["DrillingSystem", "StringHydraulics", "Bit", "Pdm", "Drawworks"])
def test_state_roll_back_and_serialise(models, name):
    fmu, vr, unzip, md = _instance(models[name])
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    dt = float(md.defaultExperiment.stepSize)
    try:
        if name == "DrillingSystem":  # leave the steady state so that the steps differ
            fmu.setReal([vr["intrinsic_energy"]], [150e6])
            fmu.setReal([vr["pump_rate"]], [0.026])
        fmu.doStep(0.0, dt)
        state = fmu.getFMUstate()
        fmu.doStep(dt, dt)
        first = fmu.getReal(outs)
        fmu.setFMUstate(state)
        fmu.doStep(dt, dt)
        again = fmu.getReal(outs)
        assert first == again
        blob = fmu.serializeFMUstate(state)
        restored = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(restored)
        fmu.doStep(dt, dt)
        assert fmu.getReal(outs) == first
        fmu.freeFMUstate(state)
        fmu.freeFMUstate(restored)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


@pytest.mark.parametrize("name", ["Bit", "StringHydraulics"])
def test_nan_input_is_refused_and_the_process_survives(models, capfd, name):
    fmu, vr, unzip, md = _instance(models[name], name=f"{name}_nan")
    dt = float(md.defaultExperiment.stepSize)
    variable = {"Bit": "bit_speed", "StringHydraulics": "pump_rate"}[name]
    try:
        good = fmu.getReal([vr[variable]])[0]
        with pytest.raises(FMICallException) as err:
            fmu.setReal([vr[variable]], [math.nan])
        assert err.value.status == 3  # fmi2Error, from the FMI front
        assert f"{variable} = nan" in capfd.readouterr().out
        with pytest.raises(FMICallException) as err:
            fmu.doStep(0.0, dt)
        assert err.value.status == 2  # fmi2Discard while the value stands refused
        assert "step refused" in capfd.readouterr().out
        fmu.setReal([vr[variable]], [good])
        fmu.doStep(0.0, dt)  # a valid value clears the refusal
        with pytest.raises(FMICallException) as err:
            fmu.doStep(dt, -dt)  # no step
        assert err.value.status == 2
        fmu.doStep(dt, dt)  # a refused step leaves the instance usable
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


def test_percent_in_a_refused_value_reaches_the_log_verbatim(models, capfd):
    """The front hands pythonfmu's text to the host as a format string with '%' escaped: a value
    like '%s%n' must be logged as it is, not read as a format by the host's logger."""
    fmu, vr, unzip, md = _instance(models["Bit"], name="bit_percent")
    try:
        with pytest.raises(FMICallException) as err:
            fmu.setString([vr["scenario"]], ["100%s%n%d"])
        assert err.value.status == 3
        assert "100%s%n%d" in capfd.readouterr().out
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


def test_unknown_value_reference_is_an_error_not_fatal(models, capfd):
    fmu, vr, unzip, md = _instance(models["Pdm"], name="pdm_vr")
    dt = float(md.defaultExperiment.stepSize)
    try:
        for call, args in (("getReal", ([99999],)), ("setReal", ([99999], [1.0])),
                           ("getString", ([vr["pipe_invariant"]],))):  # a Real read as a String
            with pytest.raises(FMICallException) as err:
                getattr(fmu, call)(*args)
            assert err.value.status == 3, call
        assert "value reference 99999" in capfd.readouterr().out
        fmu.doStep(0.0, dt)  # nothing was set: the instance steps on
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


def test_fmu_runs_in_a_non_python_host(models, tmp_path):
    """A 50-line C host (tests/c_host/host.c) with the exports `drillsim fmu-env` prints loads
    Bit.fmu's binary, sets an input to NaN (fmi2Error, then a discarded step), restores it, runs
    10 steps, reads the WOB back, frees and unloads the FMU and exits cleanly."""
    import os
    import zipfile

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    headers = Path(fmpy.__file__).parent / "c-code"
    host = tmp_path / "host"
    subprocess.run([cc, "-O1", f"-I{headers}", str(ROOT / "tests" / "c_host" / "host.c"), "-o", str(host), "-ldl"],
                   check=True)
    unzip = tmp_path / "bit"
    with zipfile.ZipFile(models["Bit"]) as z:
        z.extractall(unzip)
    md = read_model_description(str(models["Bit"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    exports = subprocess.run([str(Path(sys.executable).parent / "drillsim"), "fmu-env"],
                             capture_output=True, text=True, check=True).stdout
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}
    script = f'{exports}\nexec "{host}" "{unzip}/binaries/linux64/Bit.so" "{md.guid}" "file://{unzip}/resources" ' \
             f'{md.defaultExperiment.stepSize} 10 {vr["wob"]} {vr["bit_speed"]}\n'
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env, timeout=300)
    print(proc.stdout, proc.stderr, f"exit status {proc.returncode}")
    lines = proc.stdout.splitlines()
    value = float(next(line for line in lines if line.startswith("value ")).split()[1])
    assert abs(value - 37000.0) <= 2 * EPS * 37000.0  # measured 0: the steady WOB, printed with every digit
    assert "setReal NaN status 3" in lines and "doStep status 2" in lines
    assert any("bit_speed = nan" in line for line in lines)
    assert "freed" in lines and "unloaded" in lines
    assert proc.returncode == 0  # pythonfmu's double release at exit no longer aborts the host


def test_docs_list_every_variable():
    text = (ROOT / "docs" / "fmus.md").read_text()
    for name, cls in UNITS.items():
        assert f"### {name}" in text
        for v in cls.variables():
            assert f"`{v.name}`" in text, f"{name}.{v.name} missing from docs/fmus.md"


# ----------------------------------------------------------------------------- hosts without Python

# an output of each FMU read back by the C host
HOST_OUTPUT = {"StringHydraulics": "hook_load", "Pdm": "bit_speed", "Bit": "wob",
                 "Drawworks": "hook_load", "DrillingSystem": "wob", "Autodriller": "wob_estimate",
                 "TopDrive": "top_drive_motor_torque"}


@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    host = tmp_path_factory.mktemp("c_host") / "host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cc, "-O1", f"-I{headers}", str(ROOT / "tests" / "c_host" / "host.c"), "-o", str(host), "-ldl"],
                   check=True)
    return host


def _extracted(fmu, folder):
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    return folder


def _run_c_host(host, folder, name, steps, output, *extra, env_extra=()):
    """The C host on an extracted FMU in a clean environment (env -i, only PATH and HOME, plus
    `env_extra`): (exit status, stdout lines)."""
    import os

    md = read_model_description(str(folder / "modelDescription.xml"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    cmd = ["env", "-i", f"PATH={os.environ['PATH']}", f"HOME={os.environ['HOME']}", *env_extra, str(host),
           str(folder / "binaries" / "linux64" / f"{name}.so"), md.guid, (folder / "resources").as_uri(),
           md.defaultExperiment.stepSize, str(steps), str(vr[output]), *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    print(proc.stdout, proc.stderr, f"exit status {proc.returncode}")
    return proc.returncode, proc.stdout.splitlines()


def _value(lines):
    return float(next(line for line in lines if line.startswith("value ")).split()[1])


@pytest.mark.parametrize("name", build_fmu.FMU_NAMES)
def test_fmu_finds_its_python_in_a_clean_c_host(models, c_host, tmp_path, name):
    """With no LD_PRELOAD, PYTHONHOME or PYTHONPATH (env -i: PATH and HOME only) the C host
    loads the FMU, steps it 10 times from its steady state with the start inputs, reads a value
    back (the unit's after the same steps here), frees it and unloads it: the front loaded the
    Python recorded in the FMU by itself."""
    folder = _extracted(models[name], tmp_path / name)
    assert (folder / "resources" / "drillsim_python.txt").read_text().count("libpython=") == 1
    status, lines = _run_c_host(c_host, folder, name, 10, HOST_OUTPUT[name])
    assert status == 0
    assert "freed" in lines and "unloaded" in lines
    unit = UNITS[name]()  # the same 10 steps in this process
    unit.initialise()
    for k in range(10):
        unit.step(k * unit.dt, unit.dt)
    expected = unit.get(HOST_OUTPUT[name])
    assert abs(_value(lines) - expected) <= 2 * EPS * abs(expected)  # measured 0 on every FMU
    if name == "Bit":
        assert abs(_value(lines) - 37e3) <= 2 * EPS * 37e3


def test_fmu_whose_recorded_python_is_gone_says_so(models, c_host, tmp_path):
    """The record pointing at a libpython that was renamed away: instantiation fails with an
    fmi2Error naming the missing file and DRILLSIM_FMU_PYTHON, and the host goes on (its own exit
    status). DRILLSIM_FMU_PYTHON naming this Python then runs the FMU again."""
    import re

    folder = _extracted(models["Bit"], tmp_path / "Bit")
    record = folder / "resources" / "drillsim_python.txt"
    recorded = re.search(r"^libpython=(.*)$", record.read_text(), re.M).group(1)
    copy = tmp_path / "python" / Path(recorded).name
    copy.parent.mkdir()
    shutil.copy2(recorded, copy)
    record.write_text(record.read_text().replace(f"libpython={recorded}", f"libpython={copy}"))
    status, lines = _run_c_host(c_host, folder, "Bit", 2, "wob")
    assert status == 0 and abs(_value(lines) - 37e3) <= 2 * EPS * 37e3  # the copy is the Python it loads

    copy.rename(copy.with_name("renamed-away.so"))
    status, lines = _run_c_host(c_host, folder, "Bit", 2, "wob")
    assert status == 3 and "instantiate failed" in lines  # the host's own exit: no crash
    message = next(line for line in lines if line.startswith("[3]"))
    assert str(copy) in message and "DRILLSIM_FMU_PYTHON" in message and "is gone" in message

    status, lines = _run_c_host(c_host, folder, "Bit", 2, "wob", env_extra=[f"DRILLSIM_FMU_PYTHON={sys.executable}"])
    assert status == 0 and abs(_value(lines) - 37e3) <= 2 * EPS * 37e3

    status, lines = _run_c_host(c_host, folder, "Bit", 2, "wob",
                                env_extra=[f"DRILLSIM_FMU_PYTHON={tmp_path / 'no-such-python'}"])
    assert status == 3
    assert any("DRILLSIM_FMU_PYTHON" in line and "no-such-python" in line for line in lines if line.startswith("[3]"))


def test_terminate_after_python_was_finalised_is_refused(models, c_host, tmp_path):
    """A host that shuts the embedded Python down and then calls fmi2Terminate and
    fmi2FreeInstance (as OMSimulator does at exit): fmi2Error with a message, no segfault."""
    folder = _extracted(models["Pdm"], tmp_path / "Pdm")
    status, lines = _run_c_host(c_host, folder, "Pdm", 2, "bit_speed", "finalize")
    assert status == 0
    assert "finalized 0" in lines and "terminate status 3" in lines and "freed" in lines
    assert any("fmi2Terminate refused" in line and "finalised" in line for line in lines)
