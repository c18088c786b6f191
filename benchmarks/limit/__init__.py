"""Reference implementations of vlyap's fixed-step algorithm for the benchmark's comparison rows.

* ``limit.c``: the 2-/3-/5-DOF fixed-step algorithm in C (the 5-DOF model with its slip ratios
  and combined slip, at delta = 0 without vlyap's switch landing), one vector of points (8 with
  AVX-512, 4 with AVX2) per quantity, glibc's vector libm (the speed limit of this algorithm on
  the CPU); :func:`build_limit` compiles it with the system compiler at benchmark time,
  :func:`run_limit` runs it on the benchmark's grid.
* ``straight.py``: the straightforward Taichi kernel (one point per thread, ``ti.atan2``,
  ``ti.sin``, ``ti.cos``, ``ti.log``), run in a child process by :func:`run_straight`.

Both read vlyap's parameter vector (``ModelParams.vector``) by name, so they integrate the same
equations with the same numbers.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: the parameters limit.c reads, in its order (names of vlyap_taichi.params.PARAM_NAMES): the
#: 2-/3-DOF models' (lateral magic formula), then what the 5-DOF model adds (wheel inertia and
#: radius, drive torques, drag, longitudinal magic formula, combined-slip coefficients)
LIMIT_PARAMS = (
    "m", "Iz", "lf", "lr", "vx_fixed", "delta", "cos_d", "sin_d", "v_eps",
    "Bfy", "Cfy", "Dfy", "Efy", "Bry", "Cry", "Dry", "Ery",
    "J", "Re", "Tdf", "Tdr", "kx", "ky",
    "Bfx", "Cfx", "Dfx", "Efx", "Brx", "Crx", "Drx", "Erx",
    "rx1", "rx2", "ry1", "ry2",
)  # fmt: skip
CFLAGS = ("-O3", "-march=native", "-mprefer-vector-width=512", "-Wno-psabi", "-fopenmp")
LIBS = ("-lmvec", "-lm")


def build_limit(work: Path) -> tuple[Path | None, str]:
    """Compile limit.c into ``work``; returns (executable or None, a note on how or why not)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None, "no C compiler (cc) found: limit row skipped"
    exe = work / "limit"
    cmd = [cc, *CFLAGS, str(HERE / "limit.c"), "-o", str(exe), *LIBS]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None, f"limit row skipped: {' '.join(cmd)} failed: {p.stderr.strip()[-500:]}"
    return exe, " ".join([Path(cc).name, *CFLAGS, "limit.c", *LIBS])


def run_limit(
    exe: Path, dof: int, pvec: np.ndarray, x0: np.ndarray, t_end: float, dt: float, threads: int
) -> tuple[float, np.ndarray]:
    """Run the C limit on the initial states x0 (N, dof); returns (kernel seconds, exponents (N, dof) [1/s])."""
    from vlyap_taichi.params import PARAM_INDEX

    steps = int(round(t_end / dt))
    N = x0.shape[0]
    head = [dof, N, steps, dt, threads] + [pvec[PARAM_INDEX[k]] for k in LIMIT_PARAMS]
    with tempfile.TemporaryDirectory(prefix="vlyap-limit-") as d:
        fin, fout = Path(d) / "in.bin", Path(d) / "out.bin"
        np.concatenate([np.asarray(head, np.float64), np.ascontiguousarray(x0, np.float64).ravel()]).tofile(fin)
        subprocess.run([str(exe), str(fin), str(fout)], check=True)
        out = np.fromfile(fout, dtype=np.float64)
    return float(out[0]), out[1:].reshape(N, dof)


def run_straight(dof: int, nvy: int, nw: int, t_end: float, dt: float, threads: str, out: Path, cache: Path) -> dict:
    """The straightforward Taichi kernel in a new process; returns its timings (exponents in ``out``)."""
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    args = [str(dof), str(nvy), str(nw), repr(t_end), repr(dt), threads, str(out)]
    p = subprocess.run(
        [sys.executable, str(HERE / "straight.py"), *args],
        env=env,
        capture_output=True,
        text=True,
        cwd=tempfile.gettempdir(),
    )
    if p.returncode != 0:
        raise RuntimeError(f"straightforward kernel failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def max_change(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference [1/s] of two spectra (N, n), each point's exponents sorted first."""
    return float(np.nanmax(np.abs(np.sort(a, axis=1) - np.sort(b, axis=1))))
