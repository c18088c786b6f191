"""`vlyap figures`: the paper's study in one command (quick mode, as CI runs it)."""

import json

import numpy as np
import pytest
from helpers import refusals, refused
from vlyap_taichi.cli.main import main

from vlyap_taichi import load, plotting, study
from vlyap_taichi.result import Result

FIGS = [f"fig{k:02d}_" for k in range(3, 15)]


def test_quick_study_writes_every_figure(tmp_path, capfd):
    out = tmp_path / "figs"
    assert main(["figures", "--quick", "--out", str(out)]) == 0
    err = capfd.readouterr().err
    names = sorted(p.name for p in out.iterdir())
    pngs = [n for n in names if n.endswith(".png")]
    for prefix in FIGS:
        assert any(n.startswith(prefix) for n in pngs), (prefix, names)
    assert "fig13_5dof_lle_paper_rk4.png" in pngs and "fig14_5dof_sum_paper_rk4.png" in pngs
    for n in pngs:
        data = (out / n).read_bytes()
        assert data[:4] == b"\x89PNG" and 20_000 < len(data) < 500_000, (n, len(data))
    # one progress line per figure, the run-time summary at the end
    for k in range(3, 15):
        assert f"\nfig{k:02d}: " in err and f"-> fig{k:02d}_" in err
    assert "run times:" in err and "vlyap figures: 14 figure files" in err
    # shared runs: 2-DOF high/low, 3-DOF high/low, 5-DOF high/low (+ paper procedure), Fig. 3's run
    runs = sorted(n for n in names if n.endswith(".npz"))
    assert len(runs) == 9
    summary = json.loads((out / "summary.json").read_text())
    assert summary["quick"] is True and len(summary["figures"]) == 14
    p = summary["figures"]["fig05_2dof_lle.png"]["numbers"]["panels"]
    assert [x["run"] for x in p] == ["2dof-high", "2dof-low"]
    assert 0 < p[0]["stable_fraction"] < 1 and p[0]["stable_area_m_s_rad_s"] > 0
    r2 = summary["figures"]["fig04_5dof_low_sum_mapping.png"]["numbers"]
    assert 0 <= r2["a"]["r2"] <= 1 and r2["a"]["x_t_s"] == 6 and r2["b"]["y_t_s"] == 15
    fig3 = load(out / "run_5dof_low_fig3.npz")
    assert fig3.meta["vx0"] == 40 and fig3["lle"].shape == (9, 7)
    assert {6.0, 10.0, 15.0} <= set(np.round(fig3["snapshot_t"], 9))
    paper = load(out / "run_5dof_high_paper.npz")
    assert paper.meta["method"] == "rk4" and paper.meta["v_eps"] == 0 and paper.meta["dt"] == 0.01
    assert summary["runs"]["2dof-high"]["stable_area_m_s_rad_s"] == p[0]["stable_area_m_s_rad_s"]

    # the result files re-draw with `vlyap plot`
    assert main(["plot", str(out / "run_3dof_low.npz"), "--lsum-min", "-300", "--out", str(tmp_path / "a.png")]) == 0
    # --reuse re-draws without recomputing; --only adds to the summary
    assert main(["figures", "--quick", "--only", "5,fig07", "--reuse", "--out", str(out)]) == 0
    err = capfd.readouterr().err
    assert "reused run_2dof_high.npz" in err and "  computed " not in err and "fig09" not in err
    again = json.loads((out / "summary.json").read_text())
    assert len(again["figures"]) == 14 and again["last_invocation"]["reused_runs"] == ["2dof-high", "2dof-low"]
    # a run made with other method parameters (here: an older rk4-rho's record) is recomputed
    old = load(out / "run_2dof_low.npz")
    old.meta["integrator"] = {k: v for k, v in old.meta["integrator"].items() if k != "exact_at_rest"}
    old.save(out / "run_2dof_low.npz")
    assert main(["figures", "--quick", "--only", "5", "--reuse", "--out", str(out)]) == 0
    err = capfd.readouterr().err
    assert "reused run_2dof_high.npz" in err and "reused run_2dof_low.npz" not in err and "  computed " in err


def test_parse_only():
    assert study.parse_only([]) == tuple(range(3, 15))
    assert study.parse_only(["5", "fig07", "3-4"]) == (3, 4, 5, 7)
    assert study.parse_only(["13,14"]) == (13, 14)


@pytest.mark.parametrize(
    "args, msg",
    refusals(
        """
        --only 2          | the paper's figures with results are 3..14
        --only x          | --only expects figure numbers 3..14
        --cmap rainbowz   | unknown colour map
        --out no/such/dir | output directory does not exist
        """
    ),
)
def test_bad_input_one_line_exit_2(tmp_path, capfd, monkeypatch, args, msg):
    monkeypatch.chdir(tmp_path)
    refused(capfd, ["figures", "--quick", *args], msg)
    assert list(tmp_path.iterdir()) == []


def test_linear_fit_and_r2():
    x = np.linspace(-50, 0, 40)
    a, b, r2 = plotting.linear_fit(x, 1.5 * x - 2.0)
    assert a == pytest.approx(1.5) and b == pytest.approx(-2.0) and r2 == pytest.approx(1.0)
    rng = np.random.default_rng(1)
    y = x + rng.normal(0, 5, x.size)
    _, _, r2n = plotting.linear_fit(np.append(x, np.nan), np.append(y, 1.0))
    assert 0.5 < r2n < 1.0


def test_snapshot_view_and_settings():
    spec = np.arange(2 * 3 * 2 * 2, dtype=float).reshape(2, 3, 2, 2)
    r = Result({"lle": spec[1, ..., 0], "lsum": spec[1].sum(-1), "status": np.zeros((3, 2)),
                "snapshot_t": np.array([6.0, 15.0]), "snapshot_spectrum": spec}, {"t_end": 15.0})  # fmt: skip
    v = study.snapshot_result(r, 6.0)
    np.testing.assert_array_equal(v["lsum"], spec[0].sum(-1))
    assert v.meta["t_end"] == 6.0
    with pytest.raises(study.StudyError, match="no snapshot at t = 7"):
        study.snapshot_result(r, 7.0)
    s = study.run_settings("5dof-low-fig3", quick=False)
    assert s["vx0"] == 40 and s["t_end"] == 150 and s["snapshot_times"] == [60, 100] and s["grid"][2:] == [41, 31]
    s = study.run_settings("5dof-high-paper", quick=False)
    assert (s["method"], s["dt"], s["v_eps"], s["grid"][2:]) == ("rk4", 0.01, 0.0, [81, 51])


def test_large_grids_are_drawn_as_an_image_over_the_same_cells(monkeypatch):
    import matplotlib.pyplot as plt

    from vlyap_taichi.plotting import common

    x, y = np.linspace(-15, 15, 31), np.linspace(-1.5, 1.5, 11)
    vals = np.ma.masked_invalid(np.outer(x, y))
    fig, (a1, a2) = plt.subplots(1, 2)
    mesh = common.draw_grid(a1, x, y, vals)
    monkeypatch.setattr(common, "MESH_CELLS_MAX", 10)
    image = common.draw_grid(a2, x, y, vals)
    assert type(mesh).__name__ == "QuadMesh" and type(image).__name__ == "AxesImage"
    (x0, y0), (x1, y1) = mesh.get_datalim(a1.transData).get_points()
    assert np.allclose(image.get_extent(), [x0, x1, y0, y1])
    assert np.array_equal(image.get_array(), vals.T)  # one pixel per cell, vy along the image's x
    plt.close(fig)
