"""Issue 6: default vs 4x finer setting on 150 random points (seed 42) of the two 5-DOF grids that
failed, with kink landing (``kink_bisections`` = 12, the default) and without (0, the old method).

    python benchmarks/converge_kinks.py OUT_DIR [case ...]   # case: low-paper-12, fig3-0, ...
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

import vlyap_taichi as vl
from vlyap_taichi.api import converge
from vlyap_taichi.integrators import RK4_RHO, Integrator

GRIDS = {"low-paper": ("low", vl.PAPER_GRID, 30.0), "fig3": ("high", vl.FIG3_GRID, 40.0)}
KEYS = ("n_failed", "share_lle_within", "share_sum_within", "share_converged", "max_abs_d_lle", "max_d_lsum_rel",
        "share_came_to_rest")  # fmt: skip


def main() -> None:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for case in sys.argv[2:]:
        name, k = case.rsplit("-", 1)
        road, grid, vx0 = GRIDS[name]
        pts = grid.points()
        idx = np.random.default_rng(42).choice(len(pts), 150, replace=False)
        method = Integrator(RK4_RHO.name, RK4_RHO.zmax, RK4_RHO.max_substeps, RK4_RHO.description, int(k))
        t0 = time.time()
        c, f, s = converge(dof=5, road=road, points=pts[idx], vx0=vx0, t_end=100.0, method=method, threads=2,
                           arch="cpu")  # fmt: skip
        c.save(out / f"{case}.npz")
        row = {k2: s[k2] for k2 in KEYS}
        row.update(
            case=case, wall_s=time.time() - t0, kernel_s_coarse=c.meta["timings"]["kernel_s"],
            kernel_s_fine=f.meta["timings"]["kernel_s"], rk4_steps_coarse=int(c["rk4_steps"].sum()),
            rk4_steps_fine=int(f["rk4_steps"].sum()), kink_landings_coarse=int(c["kink_landings"].sum()),
        )  # fmt: skip
        print(json.dumps(row), flush=True)
        with open(out / "summary.jsonl", "a") as fh:
            fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
