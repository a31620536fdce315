"""Another engine runs the same system: OSP's libcosim (through libcosimpy) loads the SSP file
that build_fmu.py writes and co-simulates the four FMUs; its run of Fig. 9 agrees with the fmpy
coordinator's (both Jacobi: every FMU steps on the outputs of the last communication point).

The two engines do not hand the FMUs bit-identical times (libcosim counts integer nanoseconds),
so their runs differ by at most 2e-11 of each output until the rock hardens at t = 1 s; from
there Fig. 9 amplifies any such difference (docs/cosimulation.md), as it does a 1e-11 change of
the monolithic run's initial state."""

import sys
from pathlib import Path

import numpy as np
import pytest

libcosim = pytest.importorskip("libcosimpy.CosimExecution")
pytest.importorskip("fmpy")

from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

from drillsim.cosim.coordinator import RESULT_INPUTS, RESULT_SOURCES, cosimulate  # noqa: E402
from drillsim.compare import monolithic_rows, roundoff_floor  # noqa: E402
from drillsim.cosim.system import write_ssd  # noqa: E402
from drillsim.results import RESULT_COLUMNS  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402

STEP_NS = 1666667  # libcosim counts time in integer nanoseconds: the solver's 1/600 s, rounded


def test_libcosim_agrees_with_the_fmpy_coordinator(tmp_path):
    for name in ("StringHydraulics", "Pdm", "Bit", "Drawworks"):
        build_fmu.build(name, tmp_path)
    ssd = write_ssd(tmp_path / "fig9.ssd", scenario="fig9", fmu_folder=".")
    execution = libcosim.CosimExecution.from_ssp_file(ssp_path=str(ssd), step_size=STEP_NS)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for n, i in index.items()}
    rows = []
    for k in range(200):  # 2 s, a row every 6 steps
        assert execution.step(step_count=6)
        row = [(k + 1) * 6 * STEP_NS * 1e-9]
        for column in RESULT_COLUMNS[1:]:
            inst, var, scale = RESULT_SOURCES[column] if column in RESULT_SOURCES else RESULT_INPUTS[column]
            row.append(observer.last_real_values(index[inst], [refs[inst][var]])[0] * scale)
        rows.append(row)
    other = np.array(rows)

    ours = []
    h = STEP_NS * 1e-9  # the same time base as libcosim's
    cosimulate(ssd, scenario="fig9", t_end=1200 * h, step=h, algorithm="jacobi", extrapolation="none",
               output_interval=6 * h, on_rows=ours.extend)
    ours = np.array(ours)[1:]
    assert ours.shape == other.shape
    # until the amplification after the hardening: the same numbers to round-off
    before = ours[:, 0] <= 1.2
    for j, column in enumerate(RESULT_COLUMNS[1:], start=1):
        scale = np.max(np.abs(ours[:, j]))
        worst = np.max(np.abs(other[before, j] - ours[before, j]))
        print(f"{column}: to 1.2 s max |difference| {worst / scale if scale else worst:.1e} of its largest value")
        assert worst <= 1e-9 * scale, column
    # over the 2 s, at most what the model itself makes of a 1e-11 difference (four seeds)
    sc = load_scenario("fig9")
    floor = roundoff_floor(sc, 2.0, monolithic_rows(sc, 2.0)[0], relative=1e-11, seeds=(1, 2, 3, 4))
    for j, column in enumerate(RESULT_COLUMNS[1:], start=1):
        dev = np.sqrt(np.mean((ours[:, j] - ours[0, j]) ** 2))
        if dev == 0.0:
            continue
        nrms = np.sqrt(np.mean((other[:, j] - ours[:, j]) ** 2)) / dev
        limit = max(0.01, 2.0 * (floor[column]["nrms"] or 0.0))
        print(f"{column}: nRMS {nrms:.2e} (monolithic run moved by 1e-11: {floor[column]['nrms']})")
        assert nrms <= limit, column
