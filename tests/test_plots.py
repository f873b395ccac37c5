"""Figures of a run: PNG files drawn from a real (kinematic) run log."""

from __future__ import annotations

import numpy as np
import pytest
from sample_runs import kinematic_runlog

from wmm_qp.records.plots import render_figures
from wmm_qp.records.runlog import RunLog

MIN_PNG_BYTES = 20_000  # a drawn figure with axes, lines and labels; an empty canvas is ~5 kB


@pytest.fixture(scope="module")
def sample(robot):
    return kinematic_runlog(robot, n_ticks=600)


def test_the_papers_figures_are_drawn_as_png(sample, tmp_path):
    paths = render_figures(sample, tmp_path).written
    names = sorted(p.name for p in paths)
    assert names == [
        "fig11_joint_torques.png",
        "fig6_feae.png",
        "fig7_force_estimation.png",
        "fig9_force_displacement.png",  # the sample's meta says FEAE off
    ]
    for p in paths:
        assert p.is_file()
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size > MIN_PNG_BYTES, p.name


def test_force_estimate_figure_is_skipped_when_no_observer_ran(robot, tmp_path):
    log = kinematic_runlog(robot, n_ticks=200, observer=False)
    assert np.isnan(log["f_est_world_n"]).all()
    result = render_figures(log, tmp_path)
    assert "fig7_force_estimation.png" in result.skipped
    assert "observer" in result.skipped["fig7_force_estimation.png"]
    assert not (tmp_path / "fig7_force_estimation.png").exists()
    assert {p.name for p in result.written} >= {"fig6_feae.png", "fig11_joint_torques.png"}


def test_feae_run_gets_the_fig10_name(sample, tmp_path):
    meta = dict(sample.meta, feae={"enabled": True, "delta": [0.0, 0.0, 1.0]})
    with_feae = RunLog.from_columns({k: sample[k] for k in sample.data}, meta)
    names = {p.name for p in render_figures(with_feae, tmp_path).written}
    assert "fig10_force_displacement.png" in names
    assert "fig9_force_displacement.png" not in names


def test_empty_log_draws_nothing(robot, tmp_path):
    log = kinematic_runlog(robot, n_ticks=1)
    log.n = 0
    result = render_figures(log, tmp_path)
    assert result.written == []
    assert len(result.skipped) == 4


def test_fig11_compares_two_runs_in_two_even_columns(sample, tmp_path):
    from PIL import Image

    one = render_figures(sample, tmp_path / "one").written
    two = render_figures(sample, tmp_path / "two", against=sample).written
    w1 = Image.open(next(p for p in one if p.name.startswith("fig11"))).size[0]
    w2 = Image.open(next(p for p in two if p.name.startswith("fig11"))).size[0]
    assert w2 == pytest.approx(2 * w1, rel=0.02)


def test_fig9_10_plots_the_estimate_as_the_paper_does(sample, tmp_path, monkeypatch):
    import matplotlib.axes

    drawn = []
    real_plot = matplotlib.axes.Axes.plot

    def plot(self, *args, **kwargs):
        drawn.append(np.asarray(args[1]) if len(args) > 1 else None)
        return real_plot(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", plot)
    from wmm_qp.records import plots

    plots._fig9_10(sample, tmp_path / "f.png")
    est = sample["f_est_world_n"]
    assert any(d is not None and d.shape == est[:, 0].shape and np.array_equal(d, est[:, 0],
               equal_nan=True) for d in drawn)  # fmt: skip
