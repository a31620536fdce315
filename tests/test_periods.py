"""Natural periods of free responses of the string-and-mud solver against the periods the
geometry and boundary conditions give (drillsim.modal, transfer matrices, independent of the
finite-volume scheme)."""

import numpy as np
import pytest

from drillsim import modal
from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.solver.ports import string_alone_ports
from drillsim.solver.stepper import boundary_contexts


def _string_only(sc):
    """The string in co-simulation mode with passive ends: pump flow, wellhead pressure and
    rotary speed held at the top, the surface velocity held, the mud flux through the bit held,
    and at the bit a constant axial and torsional load (free ends for the waves)."""
    sim = Simulation(sc)
    sim.ports = string_alone_ports()
    m, ws, p = sim.model, sim.ws, sim.steady.point
    boundary_contexts(sim.U, sim.rho, m.cells, m.faces, m.params, ws.aux, ws.q, ws.slope, ws.sigma,
                      ws.q_left, ws.q_right, ws.ctx_top, ws.ctx_bottom)
    bv = ws.bvel
    bv[:] = 0.0
    bv[L.BV_TOP_U] = p["rop_m_per_s"]
    bv[L.BV_BOTTOM_W] = p["mass_flow_kg_s"]
    bv[L.BV_BOTTOM_U] = p["rop_m_per_s"]
    bv[L.BV_BOTTOM_U_SLOPE] = -1.0 / ws.ctx_bottom[L.K_ZA]  # T_e(L) held: free for axial waves
    bv[L.BV_BOTTOM_U_REF] = ws.ctx_bottom[L.K_CA]
    bv[L.BV_BOTTOM_OMEGA] = p["stator_speed_rad_s"]
    bv[L.BV_BOTTOM_OMEGA_SLOPE] = -1.0 / ws.ctx_bottom[L.K_ZT]  # B(L) held
    bv[L.BV_BOTTOM_OMEGA_REF] = ws.ctx_bottom[L.K_CT]
    bv[L.N_BVEL_LAW:] = bv[:L.N_BVEL_LAW]  # the same laws in both stages
    return sim


def _period(t, x):
    """Period of the strongest spectral line of x (Hann window, zero-padded ×16, parabolic
    interpolation of the peak)."""
    y = (x - x.mean()) * np.hanning(len(x))
    n = 16 * len(y)
    spec = np.abs(np.fft.rfft(y, n))
    freq = np.fft.rfftfreq(n, t[1] - t[0])
    k = int(np.argmax(spec[1:])) + 1
    a, b, c = np.log(spec[k - 1:k + 2])
    shift = 0.5 * (a - c) / (a - 2.0 * b + c)
    return float(1.0 / (freq[k] + shift * (freq[1] - freq[0])))


def _quarter_wave(sim):
    """The first mode shape of a string fixed at the top and free at the bit."""
    s = sim.model.well.md
    return np.sin(0.5 * np.pi * s / sim.model.well.bit_depth)


def _record(sim, t_end, read):
    n = int(round(t_end / sim.dt))
    every = 3
    t, x = [], []
    for k in range(n // every):
        sim.advance(every, out_every=10 ** 9)
        t.append(sim.time)
        x.append(read(sim))
    return np.array(t), np.array(x)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper", overrides=["numerics.elastic_areas=false"])


def test_torsional_period_fixed_top_free_bottom(paper):
    sim = _string_only(paper)
    sim.U[L.OMEGA] += 0.2 * _quarter_wave(sim)
    t, x = _record(sim, 30.0, lambda z: z.U[L.OMEGA, -1])
    measured = _period(t, x)
    expected = modal.torsional_modes(paper, n_modes=1, top="fixed", bottom="free").periods[0]
    print(f"torsional: measured {measured:.4f} s, modal {expected:.4f} s")
    # measured 4.8e-6 (the grid and the spectral peak's interpolation); 5e-5 is 10x that
    assert abs(measured / expected - 1.0) < 5e-5


def test_axial_period_fixed_top_free_bottom(paper):
    sim = _string_only(paper)
    sim.U[L.U_AX] += 1e-3 * _quarter_wave(sim)
    t, x = _record(sim, 15.0, lambda z: z.U[L.U_AX, -1])
    measured = _period(t, x)
    expected = modal.axial_modes(paper, n_modes=1, top="fixed", bottom="free").periods[0]
    print(f"axial: measured {measured:.4f} s, modal {expected:.4f} s")
    # measured 1.4e-6; 5e-5 is ~35x that, the torsional limit
    assert abs(measured / expected - 1.0) < 5e-5


def test_fluid_period_annulus_quarter_wave(paper):
    """With the flux through the bit held, the annulus is closed at the bit and open (pressure
    held) at the wellhead: a quarter wave, the mud's longest period."""
    sim = _string_only(paper)
    sim.U[L.M_O] *= 1.0 + 2e-4 * _quarter_wave(sim)
    t, x = _record(sim, 45.0, lambda z: z.rho[1, -1])
    measured = _period(t, x)
    expected = modal.fluid_modes(paper, n_modes=1, bottom="closed", friction=False).periods[0]
    print(f"fluid: measured {measured:.4f} s, modal {expected:.4f} s")
    # measured +4.4e-3: the solver's mud has friction, the modal line none (a systematic
    # difference, not noise); 1e-2 is ~2x that
    assert abs(measured / expected - 1.0) < 1e-2
