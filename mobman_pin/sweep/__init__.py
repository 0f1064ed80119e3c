"""Robustness sweeps: many runs of one scenario over sampled or gridded
parameters, compared across controller variants, on Dask.

The public entry point; the work is done by three modules, one job each:

- :mod:`mobman_pin.sweep.spec`: the sweep file (TOML), its schema and its
  validation (:func:`load_sweep`, :func:`sweep_from_dict`, :class:`Sweep`,
  :class:`Distribution`);
- :mod:`mobman_pin.sweep.runner`: the runs (:func:`run_one`, :func:`plan`,
  :func:`run`, the LocalCluster and the Dask submission);
- :mod:`mobman_pin.sweep.store`: the sweep's folder (:class:`RowStore`,
  :func:`read_rows`, :func:`read_sweep`, the identity check and the lock).

A typical use::

    from mobman_pin.sweep import load_sweep, run

    summary = run(load_sweep("my_sweep.toml"), out="sweep", workers=0)
"""

from .runner import SUBMIT_PER_THREAD, WORKER_BYTES, close_cluster, local_cluster, plan, run, run_one, worker_count
from .spec import (
    DISTRIBUTIONS,
    PARAMETER_BYTES,
    ROW_BYTES,
    RUN_DIGITS,
    SWEEP_DIR,
    Distribution,
    Sweep,
    check_tolerance,
    load_sweep,
    run_name,
    sweep_from_dict,
)
from .store import (
    FLUSH_ROWS,
    FLUSH_SECONDS,
    LOCK_FILE,
    METRICS,
    ROW_COLUMNS,
    SWEEP_FILE,
    RowStore,
    claim,
    locked,
    read_rows,
    read_sweep,
)

__all__ = [
    "DISTRIBUTIONS",
    "FLUSH_ROWS",
    "FLUSH_SECONDS",
    "LOCK_FILE",
    "METRICS",
    "PARAMETER_BYTES",
    "ROW_BYTES",
    "ROW_COLUMNS",
    "RUN_DIGITS",
    "SUBMIT_PER_THREAD",
    "SWEEP_DIR",
    "SWEEP_FILE",
    "WORKER_BYTES",
    "Distribution",
    "RowStore",
    "Sweep",
    "check_tolerance",
    "claim",
    "close_cluster",
    "load_sweep",
    "local_cluster",
    "locked",
    "plan",
    "read_rows",
    "read_sweep",
    "run",
    "run_name",
    "run_one",
    "sweep_from_dict",
    "worker_count",
]
