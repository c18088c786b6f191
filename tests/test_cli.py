"""The CLI through its real entry point: exit codes, one-line errors, no partial files."""

import numpy as np
import pytest
from vlyap_taichi.cli.app import main

from vlyap_taichi import load

SMALL = ["--nvy", "3", "--nw", "3", "--t-end", "0.5"]


def test_run_writes_result(tmp_path, capfd):
    out = tmp_path / "r.npz"
    assert main(["run", "--dof", "2", "--road", "low", *SMALL, "--out", str(out)]) == 0
    cap = capfd.readouterr()
    assert cap.out == ""  # stdout stays clean
    assert "9 points, 0 failed" in cap.err
    r = load(out)
    assert r["lle"].shape == (3, 3) and r.meta["road"] == "low" and r.meta["model"]["dof"] == 2
    assert np.all(np.isfinite(r["lle"]))


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--dof", "4"], "unknown --dof 4"),
        (["--road", "ice"], "unknown road 'ice'"),
        (["--vehicle", "truck"], "unknown vehicle 'truck'"),
        (["--nvy", "1"], "--nvy must be >= 2"),
        (["--vy-range", "5:-5"], "empty or reversed"),
        (["--dt", "0"], "--dt must be > 0"),
        (["--dt", "2", "--t-end", "1"], "must not exceed --t-end"),
        (["--t-end", "-1"], "--t-end must be > 0"),
        (["--renorm", "0"], "--renorm must be >= 1"),
        (["--log-base", "10"], "log base must be 'e' or '2'"),
        (["--dof", "2", "--vx0", "0"], "needs --vx0 > 0"),
        (["--set", "mass=3"], "unknown parameter 'mass'"),
        (["--set", "m=heavy"], "not a number"),
        (["--method", "euler"], "unknown method"),
        (["--arch", "tpu"], "unknown --arch"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, capfd, args, msg):
    out = tmp_path / "r.npz"
    assert main(["run", *SMALL, *args, "--out", str(out)]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0] and err[0].startswith("vlyap: error:"), err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_unwritable_output_directory(tmp_path, capfd):
    assert main(["run", *SMALL, "--out", str(tmp_path / "missing" / "r.npz")]) == 2
    assert "output directory does not exist" in capfd.readouterr().err


def test_version(capfd):
    assert main(["--version"]) == 0
    assert capfd.readouterr().out.startswith("vlyap ")
