"""The top drive (MODEL.md §12): its stage in closed form, the torque limit and anti-windup, the
prescribed mode as today's rotary table, a torsional wave absorbed by an impedance-matched drive
and reflected by a prescribed speed, a PI drive holding the steady state, the [top_drive]
table's bounds."""


import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.physics.top_drive import top_drive_stage
from drillsim.scenario import ScenarioError, load_scenario
from drillsim.solver import layout as L
from drillsim.solver.ports import PortSlot, TopTorsionLaw, system_ports

# a stage: J_td, k_p, k_i, T_max, Δt and the string's characteristic at the top (C_t, Z)
J, KP, KI, TMAX, DT = 1000.0, 2e4, 5e4, 50e3, 1.7e-3
Z, C = 320.0, 320.0 * 12.0 - 6000.0        # T_s = Z ω − C = 6 kN·m at ω = 12 rad/s
OLD = (11.9, 5900.0, 5950.0, 6100.0)        # ω_td, T_i, T_m, T̄_s


def _stage(invariant=C, mode=False, lag=0.0, limit=TMAX, zref=Z, old=OLD, speed_set=12.0):
    return top_drive_stage(*old, invariant, Z, speed_set, J, KP, KI, limit, lag, 8.0, zref, mode, DT)


@pytest.mark.parametrize("mode", [False, True], ids=["pi", "impedance"])
@pytest.mark.parametrize("lag", [0.0, 0.02])
def test_stage_is_backward_euler_solved_exactly(mode, lag):
    """Every relation of the stage holds at its result: J (ω − ω_old)/Δt = T_m − T_s,
    T_s = Z ω − C, the lag and filter by backward Euler, T_cmd = T_i + k_p e, T_i by
    k_i e Δt; dω/dC is the derivative of ω(C) (the stage is linear in C)."""
    w0, i0, m0, f0 = OLD
    omega, slope, integral, torque, filtered = _stage(mode=mode, lag=lag)
    ts = Z * omega - C
    tau_f = 8.0
    assert filtered == pytest.approx((tau_f * f0 / DT + ts) / (tau_f / DT + 1.0), rel=1e-14)
    ref = 12.0 - (ts - filtered) / Z if mode else 12.0
    e = ref - omega
    assert integral == pytest.approx(i0 + KI * DT * e, rel=1e-13)
    cmd = integral + KP * e
    assert abs(cmd) < TMAX
    assert torque == pytest.approx((lag * m0 / DT + cmd) / (lag / DT + 1.0), rel=1e-13)
    assert J * (omega - w0) / DT == pytest.approx(torque - ts, rel=1e-10, abs=1e-9)
    d = 1.0
    assert slope == pytest.approx((_stage(C + d, mode, lag)[0] - _stage(C - d, mode, lag)[0]) / (2 * d), rel=1e-8)


@pytest.mark.parametrize("limit", [6500.0, 0.5], ids=["6.5 kN·m", "0.5 N·m"])
@pytest.mark.parametrize("lag", [0.0, 0.02])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_torque_limit_holds_the_integrator(sign, lag, limit):
    """A command past ±T_max: the command held at ±T_max, T_m following it through the lag
    (b T_m,old + (1 − b) T_cmd, b = τ_m/(τ_m + Δt); no lag: ±T_max), T_i not advanced, the stage
    re-solved with that torque: ω = (J ω_old/Δt + T_m + C)/(J/Δt + Z), dω/dC = 1/(J/Δt + Z).
    Also a limit below 1 N·m, where the command's sign, not its size, picks the side."""
    w0, i0, m0, _f0 = OLD
    speed_set = 12.0 + sign * 5.0    # a speed step the limit cuts
    omega, slope, integral, torque, _f = _stage(limit=limit, speed_set=speed_set, lag=lag)
    b = lag / (lag + DT)
    assert torque == pytest.approx(b * m0 + (1.0 - b) * sign * limit, rel=1e-15, abs=1e-12)
    assert integral == i0
    m = J / DT
    assert omega == pytest.approx((m * w0 + torque + C) / (m + Z), rel=1e-14)
    assert slope == pytest.approx(1.0 / (m + Z), rel=1e-14)
    # unlimited, the same stage asks for more than the limit
    free = _stage(limit=1e12, speed_set=speed_set, lag=lag)
    assert sign * (free[2] + KP * (speed_set - free[0])) > limit


def _rows(sim, seconds):
    return sim.advance(int(round(seconds / sim.dt)))


def test_prescribed_is_the_rotary_table():
    """mode = "prescribed" registers ROTARY_TABLE and reproduces today's rows whatever the drive's
    gains; its top speed is ω_g and its motor torque the surface torque."""
    sc = load_scenario("fig9", overrides=("numerics.t_end=1.5",))
    other = load_scenario("fig9", overrides=('top_drive.mode="prescribed"', "top_drive.kp=3",
                                             "top_drive.ki=7", "top_drive.inertia=11",
                                             "top_drive.torque_limit=1e7"))
    a, b = Simulation(sc), Simulation(other)
    assert np.array_equal(a.ports, system_ports())
    assert a.ports[PortSlot.TOP_TORSION] == TopTorsionLaw.ROTARY_TABLE
    ra, rb = _rows(a, 1.5), _rows(b, 1.5)
    assert np.array_equal(ra, rb)
    _t, d, _b = L.split_row(ra.T)
    assert np.array_equal(d[L.D_TOP_SPEED], np.full(len(ra), 12.0))
    assert np.array_equal(d[L.D_TD_TORQUE], d[L.D_SURF_TORQUE])


def _reflected_fraction(mode):
    """A torsional pulse sent up the drill pipe of the paper's vertical well from its steady
    state: reflected energy / incident energy at a station 300 m below the top, from the
    characteristic variables w± = δB ∓ Z δω (δ: from the steady state)."""
    sc = load_scenario("paper", overrides=(f'top_drive.mode="{mode}"',))
    sim = Simulation(sc)
    cells = sim.model.cells
    md = sim.model.well.md
    z, gip = cells[L.C_ZT], cells[L.C_GIP]
    u0 = sim.U.copy()
    pulse = 0.2 * np.exp(-0.5 * ((md - 1200.0) / 120.0) ** 2)      # rad/s, up-going: δB = Z δω
    sim.U[L.OMEGA] += pulse
    sim.U[L.THETA] += z * pulse / gip
    j = int(np.argmin(np.abs(md - 300.0)))
    up, down = [], []
    for _ in range(int(round(1.0 / sim.dt))):   # the reflection passes by 0.6 s; the bit's after 1.5 s
        sim.advance(1)
        dw = sim.U[L.OMEGA, j] - u0[L.OMEGA, j]
        db = gip[j] * (sim.U[L.THETA, j] - u0[L.THETA, j])
        up.append(db + z[j] * dw)
        down.append(db - z[j] * dw)
    up, down = np.array(up), np.array(down)
    return float(np.sum(down ** 2) / np.sum(up ** 2))


def test_impedance_matched_drive_absorbs_a_torsional_wave():
    absorbed = _reflected_fraction("impedance")
    reflected = _reflected_fraction("prescribed")
    print(f"reflected energy: impedance {absorbed:.4f}, prescribed {reflected:.4f}")
    assert absorbed <= 0.05
    assert reflected >= 0.95


def test_pi_drive_holds_the_steady_state():
    """The paper's steady state with a PI drive at the top is the scheme's fixed point: residual
    at round-off, 5 s later the top speed, the motor torque and the pressures where they
    started."""
    sc = load_scenario("paper", overrides=('top_drive.mode="pi"',))
    sim = Simulation(sc)
    assert sim.ports[PortSlot.TOP_TORSION] == TopTorsionLaw.DRIVE
    assert sim.steady.residual <= 1e-10
    p = sim.steady.point
    rows = _rows(sim, 5.0)
    _t, d, b = L.split_row(rows.T)
    assert np.max(np.abs(d[L.D_TOP_SPEED] - 12.0)) <= 1e-9
    assert np.max(np.abs(b[L.B_TD_SPEED] - 12.0)) <= 1e-9
    assert np.max(np.abs(d[L.D_TD_TORQUE] - p["surface_torque_Nm"])) <= 1e-6
    assert np.max(np.abs(d[L.D_SPP] - p["standpipe_pressure_Pa"])) <= 100.0
    assert np.max(np.abs(d[L.D_BHP] - p["bottomhole_pressure_Pa"])) <= 100.0


@pytest.mark.parametrize("setting, needle", [
    ("top_drive.inertia=0", "top_drive.inertia"),
    ("top_drive.kp=-1", "top_drive.kp"),
    ("top_drive.ki=-1", "top_drive.ki"),
    ("top_drive.torque_limit=0", "top_drive.torque_limit"),
    ("top_drive.torque_lag=-0.1", "top_drive.torque_lag"),
    ("top_drive.filter_corner_frequency=0", "top_drive.filter_corner_frequency"),
    ("top_drive.impedance_scale=0", "top_drive.impedance_scale"),
    ('top_drive.mode="fast"', "prescribed"),
])
def test_bad_values_are_refused_naming_the_key(setting, needle):
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper", overrides=(setting,))
    assert needle in str(err.value)


@pytest.mark.parametrize("args, needle", [
    (["--set", "top_drive.inertia=-3"], "top_drive.inertia"),
    (["--set", 'top_drive.mode="fast"'], "impedance"),
    (["--set", 'top_drive.mode="pi"', "--set", "top_drive.ki=0"], "top_drive.ki"),
    (["--set", 'top_drive.mode="pi"', "--set", "top_drive.torque_limit=2000"], "top_drive.torque_limit"),
])
def test_cli_exits_2_naming_the_key(args, needle):
    """A bound of the table, an unknown mode (the choices named), a PI drive without integral
    term, a torque limit below the steady surface torque: one line, exit 2."""
    from click.testing import CliRunner

    from drillsim.cli import main

    result = CliRunner().invoke(main, ["steady", "paper", *args])
    text = result.output + (getattr(result, "stderr", "") or "")
    assert result.exit_code == 2, text
    assert needle in text and "Traceback" not in text


def test_compare_refuses_a_drive_the_cosimulation_lacks():
    """Against a system without a TopDrive FMU (the four-FMU system) the string's top is the
    prescribed speed: comparing a pi run against it is refused, naming the key and the system
    that holds a TopDrive; with one in the system it is not."""
    from drillsim.compare import refuse_missing_controls
    from drillsim.cosim.coordinator import CosimError

    sc = load_scenario("paper", overrides=('top_drive.mode="pi"',))
    four = {"StringHydraulics", "Drawworks", "Pdm", "Bit"}
    with pytest.raises(CosimError, match=r"top_drive\.mode = 'pi': DrillingSystem\.ssd has no TopDrive FMU.*"
                                         r"--system models/DrillingSystemControlled\.ssd"):
        refuse_missing_controls(sc, four, "DrillingSystem.ssd")
    refuse_missing_controls(sc, four | {"TopDrive"}, "DrillingSystemControlled.ssd")