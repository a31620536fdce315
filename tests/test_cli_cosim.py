"""The co-simulation commands' options, checked before any FMU starts: a refused step, an
unknown algorithm, missing FMUs and FMUs built from other sources, a surface control the system
lacks are each one line with exit code 2 saying how to fix it; `compare --system` against the
controlled system."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from drillsim.cosim.preflight import PreflightError, check_cosim_options, solver_step  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

DRILLSIM = str(Path(sys.executable).parent / "drillsim")
PARTNERS = ("StringHydraulics", "Pdm", "Bit", "Drawworks")


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    for name in PARTNERS:
        build_fmu.build(name, out)
    build_fmu.write_system(out)
    return out


def _drillsim(*args):
    return subprocess.run([DRILLSIM, *args], capture_output=True, text=True, timeout=300)


def _one_error_line(proc):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillsim: error: "), proc.stderr
    return lines[0]


def test_fresh_fmus_pass_the_checks(models):
    sc = load_scenario("fig9")
    dt = solver_step(sc)
    ssd = check_cosim_options(sc, models=models, steps=[None, dt, 3 * dt], algorithm="iterative",
                              extrapolation="none")
    assert ssd == models / "DrillingSystem.ssd"


def test_a_refused_step_exits_2_before_any_fmu_starts(models, tmp_path):
    """The FMUs take any positive step (whole solver steps and one shorter one) but not one of
    more than 2**53 solver steps, where h/Δt is no longer a whole number a float can tell:
    1e14 s at fig9's 1/600 s. The command says so on one line, before it instantiates an FMU
    (no FMU's log in the message) or makes its output folder; 0.0011 s, no whole multiple of
    the solver step, passes the check."""
    out = tmp_path / "out"
    for command in ("cosim", "compare"):
        line = _one_error_line(_drillsim(command, "fig9", "--step", "1e14", "--models", str(models),
                                         "--out", str(out)))
        assert "--step 100000000000000.0" in line and "more than 2**53" in line
        assert "fmi2" not in line and "drawworks" not in line
        assert not out.exists()
    sc = load_scenario("fig9")
    assert check_cosim_options(sc, models=models, steps=[0.0011], algorithm="gauss-seidel",
                               extrapolation="linear") == models / "DrillingSystem.ssd"


def test_a_refused_step_in_a_convergence_study_is_named(models, tmp_path):
    line = _one_error_line(_drillsim("compare", "fig9", "--steps", "0.0016666666666666668,1e14",
                                     "--models", str(models), "--out", str(tmp_path / "out")))
    assert "--steps 100000000000000.0" in line


def test_unknown_algorithm_and_extrapolation_are_one_line_each(models, tmp_path):
    proc = _drillsim("cosim", "fig9", "--algorithm", "gauss", "--extrapolation", "cubic",
                     "--models", str(models), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 2, proc.stderr
    assert "--algorithm = 'gauss'" in lines[0] and "did you mean gauss-seidel" in lines[0]
    assert "--extrapolation = 'cubic'" in lines[1] and "linear, none" in lines[1]


def test_missing_fmus_say_how_to_build_them(models, tmp_path):
    line = _one_error_line(_drillsim("cosim", "fig9", "--models", str(tmp_path / "none"),
                                     "--out", str(tmp_path / "out")))
    assert "DrillingSystem.ssd not found" in line and "python build_fmu.py" in line
    partial = tmp_path / "partial"
    shutil.copytree(models, partial)
    (partial / "Bit.fmu").unlink()
    line = _one_error_line(_drillsim("cosim", "fig9", "--models", str(partial), "--out", str(tmp_path / "out")))
    assert "Bit.fmu missing" in line and "python build_fmu.py" in line


def _as_built_before(fmu, member, text):
    """The FMU as it was built before `text` was appended to package source `member`: its
    packed copy lacks it."""
    with zipfile.ZipFile(fmu) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    packed = f"resources/drillsim/{member}"
    assert entries[packed].endswith(text)
    entries[packed] = entries[packed][:-len(text)]
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
    os.replace(tmp, fmu)


def test_fmus_built_before_a_source_change_must_be_rebuilt(models, tmp_path):
    """A Pdm.fmu built before the last line of cosim/units.py was written: the command names
    it and the file, and says to rebuild, before anything starts."""
    old = tmp_path / "old"
    shutil.copytree(models, old)
    units = Path(sys.modules["drillsim.cosim.preflight"].PACKAGE) / "cosim" / "units.py"
    last = units.read_bytes().splitlines(keepends=True)[-1]
    _as_built_before(old / "Pdm.fmu", "cosim/units.py", last)
    line = _one_error_line(_drillsim("cosim", "fig9", "--models", str(old), "--out", str(tmp_path / "out")))
    assert "Pdm.fmu" in line and "Bit.fmu" not in line
    assert "cosim/units.py" in line and f"rebuild them with `python build_fmu.py --out {old}`" in line
    with pytest.raises(PreflightError, match="Pdm.fmu"):
        check_cosim_options(load_scenario("fig9"), models=old, algorithm="gauss-seidel",
                            extrapolation="linear")


@pytest.mark.parametrize("setting, key", [((), "autodriller.mode = 'wob'"),
                                         (("--set", "top_drive.mode=impedance"), "top_drive.mode = 'impedance'")])
def test_compare_refuses_a_control_the_system_lacks(models, tmp_path, setting, key):
    """fig13-autodriller (its autodriller on) or a top drive in the impedance mode, against the
    four-FMU system: its co-simulation would leave the control out and compare two systems; refused
    on one line naming the key and the system that holds it, before any run."""
    out = tmp_path / "no"
    line = _one_error_line(_drillsim("compare", "fig13-autodriller", *setting, "--t-end", "0.1", "--models",
                                     str(models), "--out", str(out)))
    assert key in line and "has no" in line and "--system models/DrillingSystemControlled.ssd" in line
    assert not out.exists()


def test_compare_with_the_controlled_system(models, tmp_path):
    """`--system` compares against a system file: fig13-autodriller with the Autodriller and
    TopDrive FMUs, iterative, 2 s (the set point steps at 1 s): every output within the monolithic
    run's own round-off floor (the autodriller's offset column included). Measured: each nRMS
    0.13–0.45 of its floor; held to 2× the floor."""
    import json

    for name in ("Autodriller", "TopDrive"):
        build_fmu.build(name, models)
    ssd = build_fmu.write_system(models, "DrillingSystemControlled")
    out = tmp_path / "cmp"
    proc = _drillsim("compare", "fig13-autodriller", "--system", str(ssd), "--t-end", "2.0", "--algorithm",
                     "iterative", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "comparison.json").read_text())
    nrms = {k: v["nrms"] for k, v in doc["outputs"].items() if v["nrms"] is not None}
    assert "autodriller_offset_kNm" in nrms
    floor = doc["roundoff_floor"]
    ratio = {k: v / floor[k]["nrms"] for k, v in nrms.items() if floor[k]["nrms"]}
    assert max(ratio.values()) < 2.0, ratio
    line = _one_error_line(_drillsim("compare", "fig9", "--system", str(models / "nowhere.ssd"), "--t-end", "0.1",
                                     "--out", str(tmp_path / "no")))
    assert "nowhere.ssd" in line
