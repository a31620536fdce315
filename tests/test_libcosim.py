"""Another engine runs the same system: OSP's libcosim (through libcosimpy) loads the SSP file
that build_fmu.py writes and co-simulates the four FMUs; its run of Fig. 9 agrees with the fmpy
coordinator's (both Jacobi: every FMU steps on the outputs of the last communication point)."""

import sys
from pathlib import Path

import numpy as np
import pytest

libcosim = pytest.importorskip("libcosimpy.CosimExecution")
pytest.importorskip("fmpy")

from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

from drillsim.cosim.coordinator import RESULT_SOURCES, cosimulate  # noqa: E402
from drillsim.cosim.system import write_ssd  # noqa: E402
from drillsim.results import RESULT_COLUMNS  # noqa: E402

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
            inst, var, scale = RESULT_SOURCES[column]
            row.append(observer.last_real_values(index[inst], [refs[inst][var]])[0] * scale)
        rows.append(row)
    other = np.array(rows)

    ours = []
    h = STEP_NS * 1e-9  # the same time base as libcosim's
    cosimulate(ssd, scenario="fig9", t_end=1200 * h, step=h, algorithm="jacobi", extrapolation="none",
               output_interval=6 * h, on_rows=ours.extend)
    ours = np.array(ours)[1:]
    assert ours.shape == other.shape
    for j, column in enumerate(RESULT_COLUMNS[1:], start=1):
        dev = np.sqrt(np.mean((ours[:, j] - ours[0, j]) ** 2))
        if dev == 0.0:
            continue
        nrms = np.sqrt(np.mean((other[:, j] - ours[:, j]) ** 2)) / dev
        print(f"{column}: nRMS {nrms:.2e}")
        assert nrms <= 0.01, column
