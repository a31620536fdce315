"""The top drive in the coupled lines' linearisation (modal.TopDrive, MODEL.md §12): its limits
are the free and the fixed top, and the impedance tuning's effect on the paper point's modes."""

import math

import numpy as np
import pytest

from drillsim.modal import coupled_line_stability
from drillsim.modal.line_system import TopDrive, coupled_line_system
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.steady import steady_state

BAND = dict(omega_range=(0.5, 12.0), hs=(10.0, 5.0))


@pytest.fixture(scope="module")
def paper():
    return steady_state(load_scenario("paper"))


def _modes(st, top):
    m = coupled_line_stability(st, top_torsion=top, **BAND).modes
    return m.eigenvalues, m


def _near(eigs, period):
    i = int(np.argmin(np.abs(2 * math.pi / eigs.imag - period)))
    return eigs[i]


def test_a_drive_without_inertia_or_gains_is_the_free_top(paper):
    free = coupled_line_system(paper, 10.0, top_torsion="free")
    drive = coupled_line_system(paper, 10.0, top_torsion=TopDrive(0.0, 0.0, 0.0))
    e_free, _ = _modes(paper, "free")
    e_drive, _ = _modes(paper, TopDrive(0.0, 0.0, 0.0))
    assert drive.A.shape[0] == free.A.shape[0] + 3       # integral, motor torque, quill torque
    assert len(e_free) == len(e_drive)
    assert np.max(np.abs(np.sort_complex(e_free) - np.sort_complex(e_drive))) < 1e-8


def test_a_stiff_speed_loop_is_the_fixed_top(paper):
    """k_p = 10⁶ N·m·s/rad, 3000 × the pipe's torsional impedance Z_t: the top reflects the
    torsional waves as the prescribed speed does, to 1e-3 1/s on the growing 3 s pair."""
    fixed, _ = _modes(paper, "fixed")
    stiff, _ = _modes(paper, TopDrive(1000.0, 1e6, 1e6))
    for period in (3.04, 1.50, 0.57):
        assert abs(_near(stiff, period) - _near(fixed, period)) < 1e-3


def test_the_impedance_tuning_damps_the_3_s_pair_but_not_the_fast_modes(paper):
    """The reference ω_g − (T_s − T̄_s)/Z_t behind a stiff inner loop absorbs the torsional
    waves reaching the top: the 3 s pair, a standing torsional wave of the whole string, no
    longer grows (+0.0997 → −0.008 1/s). The 1.5 s and 0.57 s modes still grow (+0.22, +0.25
    1/s); with the tuning 18 % and 39 % of their energy is in the mud, whose waves reflect at the
    pump and the wellhead, which the top drive does not touch, and reach the string through the
    motor at the bit. Regression lock of this analysis (h = 10, 5 m → 0), beside the limits
    above that explain it."""
    z_t = float(paper.model.cells[L.C_ZT, 0])
    assert z_t == pytest.approx(319.06, rel=1e-4)           # I_p √(ρG) of the 5" pipe
    tuned, m = _modes(paper, TopDrive(1000.0, 1e5, 1e5, impedance=z_t, filter_time=1.0 / (2 * math.pi * 0.05)))
    slow = _near(tuned, 3.1)
    assert slow.real < 0.0 and slow.real == pytest.approx(-0.0082, abs=2e-3)
    assert _near(tuned, 1.5).real == pytest.approx(0.217, abs=0.01)
    assert _near(tuned, 0.57).real == pytest.approx(0.256, abs=0.01)


def test_a_drive_with_negative_values_is_refused():
    with pytest.raises(ValueError, match="must be ≥ 0"):
        TopDrive(-1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="must be > 0"):
        TopDrive(1000.0, 1.0, 1.0, impedance=0.0)
