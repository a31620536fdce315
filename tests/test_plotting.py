"""What the figures share: scenario values in drilling units, y-ranges and colour scales that
never show round-off as signal."""

import numpy as np

from drillsim.plotting import floor_ylim, key_label, key_unit, span_floor
from drillsim.sweep.plots import _cell_format, _colour_range, setting_text, value_text


def test_scenario_keys_in_drilling_units():
    assert key_unit("bit.wob_initial") == ("kN", 1e-3)
    assert key_label("surface.rotary_speed") == "surface.rotary_speed (rpm)"
    assert key_label("pdm.stall_torque") == "pdm.stall_torque (kN·m)"
    assert key_label("formation.intrinsic_energy") == "formation.intrinsic_energy (MPa)"
    assert key_label("surface.pump_rate") == "surface.pump_rate (L/s)"
    assert key_label("string.sections.1.outer_diameter") == "string.sections.1.outer_diameter (mm)"
    assert key_label("numerics.courant") == "numerics.courant"
    assert key_label("top_drive.kp") == "top_drive.kp (kN·m·s/rad)"
    assert value_text("top_drive.ki", "1000000.0") == "1000"
    assert value_text("surface.rotary_speed", "12.0") == "114.6"
    assert value_text("bit.wob_initial", "37500.0") == "37.5"
    assert setting_text("bit.wear_flat_width", "0.0021") == "bit.wear_flat_width = 2.1 mm (blunt)"


def test_span_floor_is_the_largest_of_relative_unit_and_given():
    assert span_floor([531.6, 531.6 + 1e-9], "kN") == 0.01 * (531.6 + 1e-9)
    assert span_floor([0.99], "1") == 0.01
    assert span_floor([2.85], "kN·m") == 0.1
    assert span_floor([0.0, 1e-15], "MPa", minimum=0.3) == 0.3


def test_a_flat_line_is_drawn_over_its_floor_without_offset():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, diff) = plt.subplots(2)
    y = 63.92083918 + 1e-9 * np.sin(np.arange(200.0))
    ax.plot(y)
    floor_ylim(ax, y, span_floor(y, "m/h"))
    d = 1e-12 * np.cos(np.arange(200.0))
    diff.plot(d)
    floor_ylim(diff, d, 2 * 4e-10, symmetric=True)
    fig.canvas.draw()
    lo, hi = ax.get_ylim()
    assert hi - lo >= 0.01 * y.max() and lo < y.min() and y.max() < hi
    assert ax.yaxis.get_offset_text().get_text() == ""
    assert diff.get_ylim() == (-4e-10, 4e-10)
    assert diff.yaxis.get_offset_text().get_text() == ""
    plt.close(fig)


def test_a_map_of_roundoff_is_one_colour():
    grids = [np.array([[8.99e-10, 9.15e-10], [np.nan, 8.34e-10]])]
    vmin, vmax = _colour_range(grids, "rpm")
    assert vmin == 8.34e-10 and vmax - vmin == 2.0
    assert _cell_format(vmin, vmax).format(8.99e-10) == "0.00"
    vmin, vmax = _colour_range([np.array([[2.5, 72.9]])], "m/h")
    assert (vmin, vmax) == (2.5, 72.9) and _cell_format(vmin, vmax).format(40.63) == "40.6"


def test_differences_are_drawn_against_the_roundoff_floor():
    """A co-simulation 1e-13 off a steady monolithic run, with a round-off floor of 1e-9 per
    output: every difference panel spans at least ± the floor, shades it, and has no offset."""
    from drillsim.compare import KEY_OUTPUTS, ROUNDOFF_BAND, differences_figure
    from drillsim.results import RESULT_COLUMNS

    t = np.linspace(0.0, 2.0, 201)
    mono = np.column_stack([t] + [np.full_like(t, 10.0 + j) for j in range(1, len(RESULT_COLUMNS))])
    cosim = mono.copy()
    cosim[:, 1:] += 1e-13 * np.sin(40 * t)[:, None]
    floor = {name: {"nrms": 1e-3, "max_abs": 1e-9} for name in RESULT_COLUMNS[1:]}
    fig = differences_figure(mono, cosim, floor=floor)
    fig.canvas.draw()
    for ax, _name in zip(fig.axes, KEY_OUTPUTS):
        lo, hi = ax.get_ylim()
        assert lo <= -1e-9 and hi >= 1e-9
        assert ax.yaxis.get_offset_text().get_text() == ""
    assert ROUNDOFF_BAND in fig.axes[0].get_legend_handles_labels()[1]
    import matplotlib.pyplot as plt
    plt.close(fig)
