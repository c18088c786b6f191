"""benchmarks/run.py --smoke: the benchmark machinery runs end to end in a few seconds."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.bench_smoke
def test_benchmark_smoke(tmp_path):
    out = tmp_path / "bench.json"
    p = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--smoke", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    doc = json.loads(out.read_text())
    (row,) = doc["rows"]
    assert row["dof"] == 2 and row["points"] == 12 and row["n_failed"] == 0
    for key in ("compile_cold_s", "compile_warm_s", "run_s", "point_steps_per_s", "speedup_vs_numpy"):
        assert row[key] > 0


@pytest.mark.bench_smoke
def test_default_vs_fixed_smoke(tmp_path):
    out = tmp_path / "dvf.json"
    p = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "default_vs_fixed.py"), "--smoke", "--cases", "3:low",
         "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    (row,) = json.loads(out.read_text())["rows"]
    (method,) = row["ratio"]
    assert row["dof"] == 3 and row["points"] == 12 and row["methods"][method]["n_failed"] == 0
    assert row["methods"][method]["substeps_over_fixed"] >= 1.0 and row["ratio"][method] > 0
