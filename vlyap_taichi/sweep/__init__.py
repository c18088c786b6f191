"""Parameter studies: batched sweeps over delta_f, vx0, road, DOF and vehicle, resumable on disk.

A sweep is the cartesian product of the given values, each case one full vy-w grid. All cases
of one DOF go to the device together (one kernel model per DOF): :func:`compute_cases` builds
the initial states and one parameter row per case and runs ONE chunked launch over
cases x points threads.

The package, by concern:

* :mod:`.parse` -- the value lists (``START:STOP:COUNT``, comma lists) and :class:`SweepError`;
* :mod:`.spec` -- :func:`make_spec` / :class:`SweepSpec`, its settings record and fingerprint,
  and how two records differ;
* :mod:`.schedule` -- cases per launch from the memory and the backend, the chunks;
* :mod:`.run` -- computing chunks of cases and the driver :func:`run_sweep`;
* :mod:`.cluster` -- chunks as Dask tasks;
* :mod:`.storage` -- the output directory: manifest, case files, ``--restart``;
* :mod:`.dataset` -- ``sweep.npz`` (and its NetCDF copy) from the finished cases.

The names below are this package's interface; import them from ``vlyap_taichi.sweep``.
"""

from __future__ import annotations

from ..settings import model_numbers
from .cluster import cluster_chunk_cases, connect, run_on_dask
from .critical import brackets, run_refine_param
from .dataset import (
    METRICS,
    SWEEP_FORMAT,
    assemble,
    dataset_bytes,
    load_sweep,
    to_xarray,
    vanishing_delta,
    write_netcdf,
)
from .parse import SweepError, parse_dofs, parse_names, parse_values
from .run import SweepRun, compute_cases, run_sweep
from .schedule import MEMORY_SHARE, TARGET_POINTS, auto_chunk_cases, available_memory, bytes_per_point, plan_chunks
from .spec import CASE_DIMS, Case, SweepSpec, make_spec, mismatch_message, setting_differences
from .storage import (
    CASE_FORMAT,
    CASES_DIR,
    DATASET,
    FIGURES_DIR,
    FORMAT_VERSION,
    MANIFEST,
    MANIFEST_FORMAT,
    NETCDF,
    CaseOutput,
    SweepDir,
)

__all__ = [
    "CASES_DIR",
    "CASE_DIMS",
    "CASE_FORMAT",
    "DATASET",
    "FIGURES_DIR",
    "FORMAT_VERSION",
    "MANIFEST",
    "MANIFEST_FORMAT",
    "MEMORY_SHARE",
    "METRICS",
    "NETCDF",
    "SWEEP_FORMAT",
    "TARGET_POINTS",
    "Case",
    "CaseOutput",
    "SweepDir",
    "SweepError",
    "SweepRun",
    "SweepSpec",
    "assemble",
    "auto_chunk_cases",
    "brackets",
    "available_memory",
    "bytes_per_point",
    "compute_cases",
    "cluster_chunk_cases",
    "connect",
    "dataset_bytes",
    "load_sweep",
    "make_spec",
    "mismatch_message",
    "model_numbers",
    "parse_dofs",
    "parse_names",
    "parse_values",
    "plan_chunks",
    "run_on_dask",
    "run_refine_param",
    "run_sweep",
    "setting_differences",
    "to_xarray",
    "vanishing_delta",
    "write_netcdf",
]
