"""The autodriller as an FMU: the controlled SSP system (the four drilling FMUs, Autodriller.fmu
and TopDrive.fmu, the drive prescribed in fig13-autodriller) against its monolithic run, Gauss–Seidel and iterative; a PI controller written
with pythonfmu alone (no drillsim in it) in the autodriller's place on fig13; the FMU's
refusals."""

import csv
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from drillsim.cosim import coordinator as co  # noqa: E402
from drillsim.cosim.fmi import CosimError  # noqa: E402
from drillsim.cosim.master import Master, OutputsCsv  # noqa: E402
from drillsim.cosim.system import write_ssd  # noqa: E402
from drillsim.monolithic import Simulation  # noqa: E402
from drillsim.results import RESULT_COLUMNS, row_from_output  # noqa: E402
from drillsim.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import build_fmu  # noqa: E402
from cosim_helpers import build_foreign_fmu, results_nrms, swap_component  # noqa: E402

# A WOB controller written with pythonfmu alone: the rig's estimate from the hook load, a PI
# sampled every `period` at the start of a step, its output the drawworks' control torque offset.
FOREIGN_PI = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class WobPi(Fmi2Slave):
        """Holds the WOB estimated from the hook load by setting the brake control torque."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.off_bottom_hook_load = 0.0
            self.set_point = 0.0
            self.kp = 0.1
            self.ki = 0.1
            self.period = 0.1
            self.hook_load = 0.0
            self.control_torque_offset = 0.0
            self._sum = 0.0
            self._samples = 0
            for name in ("off_bottom_hook_load", "set_point", "kp", "ki", "period"):
                self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.tunable))
            self.register_variable(Real("hook_load", causality=Fmi2Causality.input))
            self.register_variable(Real("control_torque_offset", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            while self._samples * self.period <= current_time + 1e-9:
                error = self.set_point - (self.off_bottom_hook_load - self.hook_load)
                self._sum += error * self.period
                self.control_torque_offset = -(self.kp * error + self.ki * self._sum)
                self._samples += 1
            return True
''')


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = tmp_path_factory.mktemp("controlled")
    for name in ("StringHydraulics", "Pdm", "Bit", "Drawworks", "Autodriller", "TopDrive", "DrillingSystem"):
        build_fmu.build(name, out)
    build_foreign_fmu(out, "WobPi", FOREIGN_PI)
    write_ssd(out / "DrillingSystemControlled.ssd", system="DrillingSystemControlled", scenario="fig13-autodriller",
              fmu_folder=".")
    return out


def _monolithic(scenario, t_end, overrides=()):
    sim = Simulation(load_scenario(scenario, overrides=overrides))
    rows = [sim.last_row] + list(sim.advance(int(round(t_end / sim.dt))))
    return np.array([row_from_output(r) for r in rows])


def _cosim(system, t_end, **kw):
    rows = []
    co.cosimulate(system, t_end=t_end, output_interval=0.01, on_rows=rows.extend, **kw)
    return np.array(rows)


@pytest.fixture(scope="module")
def monolithic_fig13_autodriller():
    return _monolithic("fig13-autodriller", 10.0)


def test_gauss_seidel_matches_the_monolithic_controlled_run(models, monolithic_fig13_autodriller):
    """fig13 with the autodriller raising the WOB set point by 15 kN at 1 s, over 10 s (the bit
    stays on bottom; stick-slip starts after 13 s). Measured: every column ≤ 4.1e-5 nRMS; held to
    1e-3, 25× that and 10× inside the 1 % asked of a first-order coupling."""
    got = _cosim(models / "DrillingSystemControlled.ssd", 10.0, algorithm="gauss-seidel")
    err = results_nrms(monolithic_fig13_autodriller, got)
    assert max(err.values()) < 1e-3, err
    assert got[-1, RESULT_COLUMNS.index("autodriller_offset_kNm")] < -4.0   # the controller acted


def test_iterative_reproduces_the_monolithic_controlled_run(models, monolithic_fig13_autodriller):
    """The iterative algorithm solves the monolithic scheme's equations; the autodriller takes
    the same samples from the same values. Measured ≤ 1.2e-10 nRMS over 10 s; held to 1e-8 (the
    fig13 round-off floor, the run against itself started 1e-14 apart, is 1.3e-8)."""
    got = _cosim(models / "DrillingSystemControlled.ssd", 10.0, algorithm="iterative")
    err = results_nrms(monolithic_fig13_autodriller, got)
    assert max(err.values()) < 1e-8, err


def _with_foreign_pi(models, parameters):
    """The controlled SSD with WobPi.fmu in the autodriller's place."""
    path = write_ssd(models / "foreign.ssd", system="DrillingSystemControlled", scenario="fig13", fmu_folder=".")
    return swap_component(path, remove="autodriller", name="controller", source="WobPi.fmu", parameters=parameters,
                          connections=(("drawworks", "hook_load", "controller", "hook_load"),
                                       ("controller", "control_torque_offset", "drawworks", "control_torque_offset")))


def test_a_foreign_controller_holds_the_wob_against_fig13s_brake_step(models, tmp_path):
    """fig13 drops the brake's control torque by 4.5 kN·m at 1 s; a PI of the user's own
    (pythonfmu alone) in the autodriller's place holds the WOB estimate at its steady value. It is
    the autodriller's wob law without limits, so the co-simulation matches the monolithic fig13
    with our autodriller holding the same set point (its limits not reached) as the drilling FMUs
    do: measured ≤ 3.2e-5 nRMS over 6 s (its offset 2.5e-6), held to 1e-3."""
    steady = Simulation(load_scenario("fig13", overrides=('autodriller.mode="wob"',))).steady.point
    ref, y0 = steady["off_bottom_hook_load_N"], steady["autodriller_signal"]
    system = _with_foreign_pi(models, {"off_bottom_hook_load": ref, "set_point": y0, "kp": 0.1, "ki": 0.1,
                                       "period": 0.1})
    outputs = tmp_path / "outputs.csv"
    rows = []
    with OutputsCsv(outputs) as sink:
        summary = co.cosimulate(system, t_end=6.0, output_interval=0.01, on_rows=rows.extend, on_outputs=sink)
    assert summary["instances"]["controller"] == "WobPi"
    assert summary["stepping_order"][0] == "controller"
    got = np.array(rows)
    want = _monolithic("fig13", 6.0, ('autodriller.mode="wob"', "autodriller.rate_limit=1e9"))
    err = results_nrms(want, got)
    assert max(err.values()) < 1e-3, err
    # the controller's own output, recorded by instance.variable, is the autodriller's: it lifts the
    # brake back against fig13's −4.5 kN·m (by 6 s +3.3 kN·m; ≈ +4.5 in the mean by 12 s)
    with open(outputs) as f:
        reader = csv.reader(f)
        header = next(reader)
        recorded = np.array([[float(x) for x in r] for r in reader])
    offset = recorded[:, header.index("controller.control_torque_offset")] / 1e3
    ours = want[:len(offset), RESULT_COLUMNS.index("autodriller_offset_kNm")]
    assert np.sqrt(np.mean((offset - ours) ** 2)) / np.ptp(ours) < 1e-3
    assert offset[-1] > 2.5


def test_the_monolithic_fmu_takes_the_autodrillers_parameters(models):
    """DrillingSystem.fmu on fig13 with `autodriller.mode = "wob"` and a gain set as FMU
    parameters runs the monolithic solver with that autodriller: the hook load equals the
    monolithic run's to 2 ulps (the same solver), and differs from fig13 without it."""
    from fmpy import simulate_fmu
    from drillsim.solver import layout as L

    overrides = ('autodriller.mode="wob"', "autodriller.wob_kp=0.2")
    sim = Simulation(load_scenario("fig13", overrides=overrides))
    rows = sim.advance(int(round(3.0 / sim.dt)))
    result = simulate_fmu(str(models / "DrillingSystem.fmu"), stop_time=3.0,
                          start_values={"scenario": "fig13", "autodriller.mode": "wob", "autodriller.wob_kp": 0.2},
                          output_interval=sim.dt * sim.model.out_every)
    idx = [int(np.argmin(np.abs(result["time"] - t))) for t in rows[:, 0]]
    want = rows[:, 1 + L.D_HOOK]
    assert np.max(np.abs(result["hook_load"][idx] - want)) <= 2 * np.finfo(float).eps * np.max(np.abs(want))
    plain = Simulation(load_scenario("fig13")).advance(int(round(3.0 / sim.dt)))
    assert np.max(np.abs(plain[:, 1 + L.D_HOOK] - want)) > 100.0   # the autodriller acted


@pytest.mark.parametrize("name, value, says", [
    ("autodriller.sample_period", 0.0, "autodriller.sample_period"),
    ("autodriller.wob_kp", -1.0, "autodriller.wob_kp"),
    ("autodriller.mode", "sideways", "autodriller.mode"),
])
def test_the_fmu_refuses_bad_values_with_fmi2error(models, name, value, says):

    with pytest.raises(CosimError) as err:
        Master(models / "DrillingSystemControlled.ssd", parameters={name: value}).free()
    assert says in str(err.value)


def test_the_sampled_autodriller_is_stepped_once_per_sample(models):
    """The coordinator steps the Autodriller only where a sample falls due, over to the next
    such communication point: 1.5 s at the solver step is 900 steps of the drilling FMUs and 15
    of the autodriller (its samples at 0, 0.1, … 1.4 s), and every results row equals the one of
    stepping it every communication step, bit for bit."""
    from drillsim.cosim.coordinator import Coordinator

    def run(sampled):
        coord = Coordinator(models / "DrillingSystemControlled.ssd")
        calls = []
        advance = coord.advance
        coord.advance = lambda t, h, name: (calls.append((name, h)), advance(t, h, name))
        if not sampled:
            coord._sampled = {}
        try:
            h = coord.step_size
            rows = []
            for k in range(900):
                coord.step(k * h, h)
                rows.append(coord.row((k + 1) * h))
        finally:
            coord.free()
        return np.array(rows), [c for c in calls if c[0] == "autodriller"], h

    rows, calls, h = run(True)
    every, calls_every, _h = run(False)
    assert len(calls) == 15 and len(calls_every) == 900
    assert all(abs(span - 60 * h) < 1e-9 for _name, span in calls)
    assert np.array_equal(rows, every)
