"""The sweep metric from the linearisation (max_growth_rate: no time stepping) and its map with
the σ = 0 contour; the shipped stability-wob-rpm and top-drive-tuning sweeps."""

import pytest

from drillsim import sweep as S
from drillsim.scenario import load_scenario
from drillsim.stability import stability_report
from drillsim.sweep.plots import plot_map
from drillsim.sweep.spec import cell_text


def test_the_shipped_stability_sweep_reads_and_holds_the_papers_point():
    sweep = S.load_sweep("stability-wob-rpm")
    assert sweep.steady_only and "max_growth_rate" in sweep.metrics
    cols = sweep.columns()
    assert "max_growth_rate" in cols and "max_growth_rate_mean" not in cols
    wobs, rpms = sweep.vary["bit.wob_initial"], sweep.vary["surface.rotary_speed"]
    paper = load_scenario("paper")
    assert min(wobs) < paper["bit"]["wob_initial"] < max(wobs)
    assert paper["surface"]["rotary_speed"] in rpms


def test_max_growth_rate_is_the_stability_report_and_no_run_is_marched():
    sc = load_scenario("paper")
    out = S.run_metrics(sc, 0.0, 0.0, metrics=("max_growth_rate", "rop_m_per_h"))
    # the same eigen-sweep; ARPACK's random start vector moves the last bits only
    assert out["max_growth_rate"] == pytest.approx(stability_report(sc, n_modes=1)["max_growth_rate_per_s"],
                                                   rel=1e-12)
    assert out["max_growth_rate"] == pytest.approx(0.2626, rel=0.02)   # the 0.57 s mode (docs/validation.md)
    assert out["rop_m_per_h_ptp"] == 0.0 and out["period_s"] != out["period_s"]   # steady: NaN period


def test_a_misspelt_stability_metric_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "paper"\nrun_length = 0.0\nmetrics = ["max_growth_rates"]\n'
                    '[vary]\n"bit.wob_initial" = [30e3, 40e3]\n')
    with pytest.raises(S.SweepError, match="unknown column 'max_growth_rates' .did you mean max_growth_rate"):
        S.load_sweep(path)


def test_the_map_draws_the_neutral_contour_where_sigma_changes_sign(tmp_path):
    """Rows whose σ crosses zero: the map carries one contour at σ = 0 (read back from the
    figure); rows all of one sign: none."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = tmp_path / "s.toml"
    path.write_text('base = "paper"\nrun_length = 0.0\nmetrics = ["max_growth_rate"]\n'
                    '[vary]\n"bit.wob_initial" = [20e3, 30e3, 40e3]\n"surface.rotary_speed" = [8.0, 12.0, 16.0]\n')
    sweep = S.load_sweep(path)
    drawn = {}
    real_savefig = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        drawn["fig"] = fig
        return real_savefig(fig, *args, **kwargs)

    for shift, expect in ((-0.05, True), (+0.2, False)):
        rows = [{"bit.wob_initial": cell_text(w), "surface.rotary_speed": cell_text(r),
                 "max_growth_rate": (w / 1e3 - 30.0) * 0.01 + (12.0 - r) * 0.005 + shift + 0.05, "error": ""}
                for w in (20e3, 30e3, 40e3) for r in (8.0, 12.0, 16.0)]
        plt.Figure.savefig = keep
        try:
            assert plot_map(sweep, rows, "max_growth_rate", "σ (1/s)", "1/s", tmp_path / "m.png",
                            some_failed=False, contour_at=0.0)
        finally:
            plt.Figure.savefig = real_savefig
        ax = drawn["fig"].axes[0]
        contours = [c for c in ax.collections if type(c).__name__ in ("QuadContourSet", "ContourSet")
                    or hasattr(c, "levels")]
        assert bool(contours) is expect
        if expect:
            assert list(contours[0].levels) == [0.0]


# ------------------------------------------------------------------ the top-drive tuning map

def test_the_shipped_top_drive_tuning_sweep_reads_and_holds_the_papers_point():
    """kp × ki in decades (pi mode) at the paper's point, stability metric only, listed among
    the shipped sweeps; the scenario's default gains are grid points."""
    sweep = S.load_sweep("top-drive-tuning")
    assert "top-drive-tuning" in S.shipped_sweeps()
    assert sweep.steady_only and list(sweep.metrics) == ["max_growth_rate"]
    assert "max_growth_rate" in sweep.columns()
    assert sweep.fixed["top_drive.mode"] == "pi"
    kps, kis = sweep.vary["top_drive.kp"], sweep.vary["top_drive.ki"]
    assert len(kps) == len(kis) == 5
    for values in (kps, kis):                 # log-spaced: one decade apart
        assert all(b / a == pytest.approx(10.0) for a, b in zip(values, values[1:]))
    paper = load_scenario(sweep.base, overrides=sweep.fixed)
    assert paper["top_drive"]["kp"] in kps and paper["top_drive"]["ki"] in kis
    z_t = 319.06                               # the pipe's torsional impedance: inside the grid
    assert min(kps) < z_t < max(kps)


@pytest.mark.parametrize("kp, ki", [(1e2, 1e3), (1e6, 1e6)])
def test_top_drive_tuning_points_give_a_finite_growth_rate(kp, ki):
    """Two corners of the map through the sweep's own path: a finite σ, the 0.57 s mode's
    (unstable with every tuning, docs/control.md); the stiff corner is the rotary table's σ."""
    import math
    sweep = S.load_sweep("top-drive-tuning")
    sc = sweep.scenario({"top_drive.kp": kp, "top_drive.ki": ki})
    assert sc["top_drive"]["mode"] == "pi" and sc["top_drive"]["kp"] == kp
    out = S.run_metrics(sc, 0.0, 0.0, metrics=sweep.metrics)
    sigma = out["max_growth_rate"]
    assert math.isfinite(sigma) and sigma > 0.0
    if kp == 1e6:
        assert sigma == pytest.approx(0.2626, abs=2e-3)      # stiff loop = prescribed speed
    else:
        assert sigma == pytest.approx(0.2679, abs=3e-3)      # the map's cell (100, 1000)
