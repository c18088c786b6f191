"""`vlyap converge`: the same case at the chosen setting and a 4x finer one, compared per point."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .app import app
from .common import check_arch, check_writable, init_backend, log, npz_path
from .options import CASE, Options, expand_groups, group, opt_arch, opt_figure, opt_out_result, opt_threads
from .settings import case_settings


@app.command()
@expand_groups
def converge(
    opts: Options = group(*CASE),
    out: Path | None = opt_out_result("vlyap-converge-<dof>dof-<road>.npz"),
    figure: bool = opt_figure("the map of the changes"),
    arch: str = opt_arch(),
    threads: int | None = opt_threads(),
) -> None:
    """Run a case at the chosen setting and at a 4x finer one (dt/4; rk4-rho also zmax/4; exp-midpoint its step
    bounds h_max, h_slow, z_max / 4 and its error tolerance / 64) and report,
    per point and in summary, the change of the largest exponent and of the exponent sum; writes the
    coarse result with d_lle, d_lsum_rel, converged arrays and a PNG map of the changes (--no-figure skips it)."""
    from vlyap_taichi import api, plotting

    check_arch(arch, threads)
    case, n_points = case_settings(opts)
    out_path = npz_path(out, f"vlyap-converge-{opts.dof}dof-{opts.road}.npz")
    check_writable(out_path)
    init_backend(arch, threads, "converge")
    log(f"vlyap converge: {n_points} points at the chosen and the 4x finer setting ...")
    t0 = time.perf_counter()
    coarse, _fine, s = api.converge(**case, arch=arch, threads=threads)
    coarse.save(out_path)
    written = str(out_path)
    if figure:
        fig_path = out_path.with_suffix(".png")
        data = plotting.map_data(coarse, panels=("d_lle", "d_lsum"))
        plotting.save_figure(plotting.map_figure(data, cmap="magma"), fig_path)
        written += f" + {fig_path}"
    print(json.dumps({k: v for k, v in s.items() if k != "fine_setting"}, indent=1))
    log(
        f"vlyap converge: {100 * s['share_converged']:.1f} % of {s['n_points']} points converged "
        f"(|dLLE| <= {s['lle_tol']:g}: {100 * s['share_lle_within']:.1f} %, |dsum|/|sum| <= {s['sum_tol_rel']:g}: "
        f"{100 * s['share_sum_within']:.1f} %), {s['n_failed']} failed, came to rest "
        f"{100 * s['share_came_to_rest']:.1f} %, wall {time.perf_counter() - t0:.1f} s -> {written}"
    )
