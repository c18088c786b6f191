"""The result summary (vlyap show) and the figure data (vlyap plot) as library functions."""

import json

import numpy as np
import pytest

from vlyap_taichi import plotting
from vlyap_taichi.api import compute
from vlyap_taichi.grid import Grid
from vlyap_taichi.summary import format_summary, summarize, summary_warnings


@pytest.fixture(scope="module")
def res():
    return compute(dof=2, road="high", grid=Grid((-10, 10), (-1, 1), 4, 3), t_end=0.5)


def test_summary_fields(res):
    s = summarize(res)
    json.dumps(s, allow_nan=False)  # JSON-ready
    assert s["model"] == "2dof" and s["road"] == "high" and s["source"]["nvy"] == 4 and s["points"] == 12
    assert s["lle"]["min"] == pytest.approx(res["lle"].min()) and s["lsum"]["max"] == pytest.approx(res["lsum"].max())
    assert s["lle"]["median"] == pytest.approx(np.median(res["lle"]))
    assert s["backend"]["arch"] == "cpu" and s["run_time_s"]["wall"] > 0
    assert s["sum_minus_trace_max"] < 1e-3 and summary_warnings(s) == []
    text = format_summary(s)
    assert "4 x 3 points" in text and "1/s" in text


def test_map_data_masks_thresholds_and_failures(res):
    d = plotting.map_data(res, lsum_min=float(np.median(res["lsum"])))
    lle, lsum = d.panels
    assert not lle.values.mask.any() and lsum.hidden.sum() == (res["lsum"] < np.median(res["lsum"])).sum()
    assert lsum.values.mask.sum() == lsum.hidden.sum() and d.unit == "1/s"
    assert "2-DOF" in d.title and "T = 0.5 s" in d.title
    fig = plotting.map_figure(d)
    labels = [ax.get_xlabel() for ax in fig.axes[:2]]
    assert labels == ["initial lateral velocity vy [m/s]"] * 2
    assert fig.axes[0].get_ylabel() == "initial yaw rate ω [rad/s]"
    cbar_labels = [ax.get_ylabel() for ax in fig.axes[2:]]
    assert any("[1/s]" in lab and "largest" in lab for lab in cbar_labels)
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert "failed points: 0" in legend and any("(hidden)" in t for t in legend)


def test_figure_format_and_cmap_checks():
    assert plotting.figure_format("a.PNG") == "png"
    with pytest.raises(plotting.PlotError, match="choose one of: .png, .pdf, .svg"):
        plotting.figure_format("a.gif")
    with pytest.raises(plotting.PlotError, match="unknown colour map"):
        plotting.check_cmap("nope")
