"""Robustness sweeps: many runs of one scenario over sampled or gridded
parameters, compared across controller variants, on Dask.

A sweep file (TOML) names a base scenario and, for any scenario key, a
distribution (``uniform``, ``normal``, ``loguniform``, ``choice``) or a grid,
the number of samples, the variants to compare on the same samples and a
seed::

    name = "my_sweep"
    scenario = "paper_impact"            # a shipped name, or a path relative to this file
    samples = 100
    seed = 1
    [set]                                # fixed overrides of the base scenario
    duration = 20.0
    [parameters]                         # one distribution per key
    "uncertainty.payload" = { uniform = [0.0, 1.0] }
    "uncertainty.base_mass_scale" = { normal = [1.0, 0.1] }
    [variants]                           # overrides per variant
    PD = { "observer.form" = "off" }
    PD-DOB = {}

(or ``[grid]`` with a list of values per key instead of ``samples`` and
``[parameters]``). Run r = s * V + v is sample s of variant v; sample s's
numbers come from ``numpy.random.SeedSequence(seed).spawn(samples)[s]``, so
the sampled parameters do not depend on the number of workers or the order
in which runs finish. A scenario with sensors gets its noise seed from the
same sequence.

:func:`run` executes the runs serially (``workers=0``), on a
``dask.distributed.LocalCluster`` it starts (one single-threaded worker
process per core, dashboard on loopback) or on any Dask scheduler
(``client``). Rows are written to ``DIR/rows/part-*.parquet`` in batches as
runs complete, each part atomically; a run is keyed by its index and the
hash of its resolved scenario, so running the same sweep into the same folder
again computes only the missing runs. A run that raises (divergence,
singularity) is a row with its status and message. Ctrl-C or SIGTERM keeps
every completed row.
"""

from __future__ import annotations

import functools
import io
import json
import math
import time
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Callable

import numpy as np

from .exceptions import MobmanError, ScenarioError
from .interrupts import deferred
from .results import atomic_write, write_json
from .scenario import NAME_PATTERN, Scenario, load_scenario, scenario_path, tomllib
from .validation import suggest

SWEEP_DIR = Path(__file__).resolve().parent / "sweeps"
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
SWEEP_KEYS = ("name", "description", "scenario", "samples", "seed", "set", "parameters", "grid", "variants",
              "tolerance")

#: Rows are flushed to a Parquet part at least this often [s] and every this many runs.
FLUSH_SECONDS: float = 5.0
FLUSH_ROWS: int = 50

#: Longest sweep name: a run is named NAME_00042, within a scenario's 100 characters.
SWEEP_NAME_LENGTH: int = 94

#: Metric columns of a row (from the run's TrackingMetrics), [m] and [N m].
METRICS = ("max_abs_e", "max_abs_ex", "max_abs_ey", "rms_norm", "torque_noise", "peak_tau")


# ----------------------------------------------------------------- the file
@dataclass(frozen=True)
class Distribution:
    """How one scenario key is sampled.

    Attributes:
        key: The dotted scenario key (``uncertainty.payload``).
        kind: "uniform" [low, high], "normal" [mean, std], "loguniform"
            [low, high] (both > 0) or "choice" [values...].
        parameters: The numbers (or values, for choice) in brackets above.
    """

    key: str
    kind: str
    parameters: tuple

    def __post_init__(self):
        where = f"parameters.{self.key!r}"
        params = self.parameters
        object.__setattr__(self, "parameters", tuple(params) if isinstance(params, (list, tuple)) else (params,))
        if self.kind not in DISTRIBUTIONS:
            raise ScenarioError(f"{where}: unknown distribution {self.kind!r}{suggest(self.kind, DISTRIBUTIONS)}; "
                                f"allowed: {', '.join(DISTRIBUTIONS)}")
        p = self.parameters
        if self.kind == "choice":
            if not p:
                raise ScenarioError(f"{where}: choice needs at least one value, got {list(p)}")
            return
        if len(p) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                  for v in p):
            raise ScenarioError(f"{where}: {self.kind} takes two finite numbers, got {list(p)}")
        a, b = p
        if self.kind in ("uniform", "loguniform") and not a < b:
            raise ScenarioError(f"{where}: {self.kind} = {list(p)}: needs low < high")
        if self.kind == "loguniform" and not a > 0:
            raise ScenarioError(f"{where}: loguniform = {list(p)}: needs low > 0")
        if self.kind == "normal" and not b > 0:
            raise ScenarioError(f"{where}: normal = {list(p)}: needs a standard deviation > 0")

    def sample(self, rng: np.random.Generator):
        a = self.parameters
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        value = a[int(rng.integers(len(a)))]
        return value.item() if isinstance(value, np.generic) else value

    def extremes(self) -> list:
        """Values that validation tries: the ends of the range, every choice."""
        if self.kind == "choice":
            return list(self.parameters)
        if self.kind == "normal":
            return [self.parameters[0]]
        return list(self.parameters)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep (see the module's docstring for the file)."""

    name: str
    base: Scenario
    samples: int
    seed: int
    variants: dict = field(default_factory=dict)
    distributions: tuple = ()
    grid: dict = field(default_factory=dict)
    tolerance: float = 0.01
    description: str = ""
    source: str = ""

    @property
    def n_samples(self) -> int:
        return int(np.prod([len(v) for v in self.grid.values()])) if self.grid else self.samples

    @property
    def n_runs(self) -> int:
        return self.n_samples * len(self.variants)

    @property
    def swept_keys(self) -> list[str]:
        return list(self.grid) if self.grid else [d.key for d in self.distributions]

    def sampled(self, sample: int) -> dict:
        """The swept parameters of sample ``sample`` (grid point or draw), and
        the sample's own seed for the scenario's noise."""
        # the child SeedSequence(seed).spawn(n)[sample] is, exactly, this one
        child = np.random.SeedSequence(self.seed, spawn_key=(sample,))
        if self.grid:
            values = list(product(*self.grid.values()))[sample]
            params = dict(zip(self.grid, values))
        else:
            rng = np.random.default_rng(child)
            params = {d.key: d.sample(rng) for d in self.distributions}
        return {"parameters": params, "noise_seed": int(child.generate_state(1)[0])}

    def to_json(self) -> dict:
        """Everything needed to rebuild the sweep's runs (:meth:`from_json`)."""
        return {"name": self.name, "description": self.description, "source": self.source,
                "base": self.base.to_dict(), "samples": self.samples, "seed": self.seed,
                "variants": self.variants, "tolerance": self.tolerance, "grid": self.grid,
                "parameters": {d.key: {d.kind: list(d.parameters)} for d in self.distributions},
                "runs": self.n_runs, "swept": self.swept_keys}

    @classmethod
    def from_json(cls, info: dict) -> "Sweep":
        """The sweep written by :meth:`to_json` (e.g. into a sweep folder's sweep.json)."""
        return cls(name=info["name"], base=Scenario.from_dict(info["base"]), samples=info["samples"],
                   seed=info["seed"], variants=info["variants"], tolerance=info["tolerance"], grid=info["grid"],
                   distributions=tuple(Distribution(k, *next(iter(v.items())))
                                       for k, v in info["parameters"].items()),
                   description=info.get("description", ""), source=info.get("source", ""))

    def scenario(self, run_index: int) -> tuple[Scenario, dict]:
        """The resolved scenario of a run and its description (sample, variant, parameters)."""
        names = list(self.variants)
        sample, variant = divmod(run_index, len(names))
        drawn = self.sampled(sample)
        values = {**drawn["parameters"], **self.variants[names[variant]], "name": f"{self.name}_{run_index:05d}"}
        if self.base.sensors.enabled:
            values["sensors.seed"] = drawn["noise_seed"]
        return self.base.with_values(values), {"run": run_index, "sample": sample, "variant": names[variant], **drawn}


def load_sweep(path: str | Path, overrides: list[str] | None = None) -> Sweep:
    """Read and validate a sweep file whole before anything runs.

    ``overrides`` (``key=value``) apply to the base scenario, as ``--set``.

    Raises:
        ScenarioError: The first problem, naming the key and the value.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"sweep file {path} does not exist" if not path.exists() else f"{path} is not a file")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path} is not a TOML file: {exc}") from None
    return sweep_from_dict(raw, path, overrides)


def sweep_from_dict(raw: dict, path: Path = Path("sweep.toml"), overrides: list[str] | None = None) -> Sweep:
    """Validate a sweep table (as read from TOML); see :func:`load_sweep`."""
    where = str(path)
    for key in raw:
        if key not in SWEEP_KEYS:
            raise ScenarioError(f"{where}: unknown key {key!r}{suggest(key, SWEEP_KEYS)}; allowed: {', '.join(SWEEP_KEYS)}")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or len(name) > SWEEP_NAME_LENGTH:
        raise ScenarioError(f"name = {name!r}: expected 1-{SWEEP_NAME_LENGTH} letters, digits, '_', '.' or '-', "
                            "starting with a letter or digit (it names every run)")
    base_name = raw.get("scenario")
    if not isinstance(base_name, str):
        raise ScenarioError(f"scenario = {base_name!r}: expected the name of a shipped scenario or a path")
    base_file = Path(base_name)
    if base_file.suffix == ".toml" and not base_file.is_absolute():
        base_file = path.parent / base_file
    base = load_scenario(scenario_path(str(base_file)), list(overrides or []))
    fixed = _table("set", raw.get("set", {}))
    if fixed:
        base = _with(base, fixed, "set")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"seed = {seed!r}: expected a whole number >= 0")
    tolerance = raw.get("tolerance", 0.01)
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not tolerance > 0:
        raise ScenarioError(f"tolerance = {tolerance!r}: expected a positive number of metres")
    has_grid, has_parameters = "grid" in raw, "parameters" in raw
    if has_grid and (has_parameters or "samples" in raw):
        raise ScenarioError(f"{where}: a [grid] and samples/[parameters] at once; a sweep is one or the other")
    distributions, grid, samples = (), {}, 0
    if has_grid:
        for key, values in _table("grid", raw["grid"]).items():
            if not isinstance(values, list) or not values:
                raise ScenarioError(f"grid.{key!r} = {values!r}: expected a non-empty list of values")
            grid[key] = list(values)
    else:
        samples = raw.get("samples", 1)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise ScenarioError(f"samples = {samples!r}: expected a whole number >= 1")
        dists = []
        for key, spec in _table("parameters", raw.get("parameters", {})).items():
            if not isinstance(spec, dict) or len(spec) != 1:
                raise ScenarioError(f"parameters.{key!r} = {spec!r}: expected one distribution, "
                                    f"e.g. {{ uniform = [0.8, 1.2] }}")
            (kind, params), = spec.items()
            dists.append(Distribution(key, kind, params))
        distributions = tuple(dists)
    variants = _table("variants", raw.get("variants", {"default": {}}))
    if not variants:
        raise ScenarioError("[variants]: expected at least one variant (e.g. PD-DOB = {})")
    for variant, table in variants.items():
        if not NAME_PATTERN.fullmatch(variant):
            raise ScenarioError(f"variants.{variant!r}: a variant's name names its files: letters, digits, "
                                "'_', '.' or '-', starting with a letter or digit")
        _table(f"variants.{variant}", table)
    sweep = Sweep(name=name, base=base, samples=samples, seed=seed, variants=variants, distributions=distributions,
                  grid=grid, tolerance=float(tolerance), description=str(raw.get("description", "")),
                  source=str(path))
    # every key and range is tried before anything runs: each variant with
    # each end of every distribution (or every grid value)
    for variant, table in variants.items():
        trial = _with(base, table, f"variants.{variant}")
        for key, values in (grid.items() if grid else ((d.key, d.extremes()) for d in distributions)):
            for value in values:
                _with(trial, {key: value}, f"{'grid' if grid else 'parameters'}.{key!r}")
    sweep.scenario(0)
    return sweep


def _table(name: str, value) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"[{name}] must be a table, got {value!r}")
    return value


def _with(scenario: Scenario, table: dict, where: str) -> Scenario:
    try:
        return scenario.with_values(table)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


# ------------------------------------------------------------------ one run
@functools.lru_cache(maxsize=4)
def _robot(spec):
    return spec.load()


def run_one(table: dict, run: dict) -> dict:
    """Run one resolved scenario (as its table) and return its row. Runs on
    a worker; it never raises for a run that fails: the row says why."""
    from .experiment import run as run_scenario

    started = time.perf_counter()
    row = {"run": run["run"], "sample": run["sample"], "variant": run["variant"], "digest": run["digest"],
           "backend": "", **{f"param.{k}": _scalar(v) for k, v in run["parameters"].items()}}
    try:
        scenario = Scenario.from_dict(table)
        result = run_scenario(scenario, _robot(scenario.robot))
        if result.partial:  # a signal stopped the simulation: stop the sweep, record no half run
            raise KeyboardInterrupt
        metrics = result.metadata["metrics"]
        row.update(status="ok", message=result.message, backend=result.backend)
    except MobmanError as exc:
        partial = getattr(exc, "result", None)
        metrics = getattr(partial, "metadata", {}).get("metrics") or {}
        row["backend"] = getattr(partial, "backend", "")
        row.update(status="diverged" if "diverged" in str(exc) else "error", message=str(exc))
    row.update(_metric_columns(metrics))
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _scalar(value):
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return value


def _metric_columns(metrics: dict) -> dict:
    if not metrics:
        return {name: float("nan") for name in METRICS}
    worst = max(metrics["max_abs_ex"], metrics["max_abs_ey"])
    return {"max_abs_e": worst, "max_abs_ex": metrics["max_abs_ex"], "max_abs_ey": metrics["max_abs_ey"],
            "rms_norm": metrics["rms_norm"], "torque_noise": metrics["torque_noise"],
            "peak_tau": max(metrics["peak_tau"])}


# ------------------------------------------------------------------- tables
class RowStore:
    """The sweep's table in ``folder/rows``: Parquet parts written atomically."""

    def __init__(self, folder: Path):
        self.folder = Path(folder) / "rows"
        self.folder.mkdir(parents=True, exist_ok=True)
        self.pending: list[dict] = []
        self.last_flush = time.monotonic()

    def existing(self) -> dict[tuple[int, str], dict]:
        """Completed rows already on disk, keyed by (run, digest)."""
        return {(r["run"], r["digest"]): r for r in read_rows(self.folder.parent)}

    def add(self, row: dict) -> None:
        self.pending.append(row)
        if len(self.pending) >= FLUSH_ROWS or time.monotonic() - self.last_flush > FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows as one new part (signals wait for it)."""
        if not self.pending:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        with deferred():
            table = pa.Table.from_pylist(self.pending)
            index = len(list(self.folder.glob("part-*.parquet")))
            path = self.folder / f"part-{index:05d}-{self.pending[0]['run']:06d}.parquet"
            buffer = io.BytesIO()
            pq.write_table(table, buffer)
            atomic_write(path, lambda handle: handle.write(buffer.getvalue()), binary=True)
            self.pending = []
            self.last_flush = time.monotonic()


def read_rows(folder: str | Path) -> list[dict]:
    """Every row of a sweep folder, one per run (the last written wins), by run index."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((Path(folder) / "rows").glob("part-*.parquet"))
    if not parts:
        return []
    try:
        table = pa.concat_tables([pq.read_table(p) for p in parts], promote_options="default")
    except Exception as exc:  # pyarrow raises many kinds for a damaged file
        raise MobmanError(f"{folder}/rows holds a file that is not a sweep table: {exc}") from exc
    rows = {}
    for row in table.to_pylist():
        rows[row["run"]] = row
    return [rows[k] for k in sorted(rows)]


# --------------------------------------------------------------------- runs
def plan(sweep: Sweep) -> list[tuple[dict, dict]]:
    """(resolved scenario table, run description with its digest) of every run."""
    out = []
    for index in range(sweep.n_runs):
        scenario, run = sweep.scenario(index)
        table = scenario.to_dict()
        run["digest"] = scenario.digest()
        out.append((table, run))
    return out


def run(
    sweep: Sweep,
    client=None,
    out: str | Path = "sweep",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Run (or resume) a sweep into ``out``; returns a summary.

    Args:
        sweep: A validated sweep (:func:`load_sweep`).
        client: A ``dask.distributed.Client``; None starts a LocalCluster of
            ``workers`` processes (default: the number of cores), or with
            ``workers=0`` runs serially in this process without Dask.
        out: The sweep's folder (rows, summary, report).
        progress: Called with (done, total) after each run.

    Returns:
        {"computed": runs computed now, "skipped": runs found done, "total": ...}
    """
    out = Path(out)
    store = RowStore(out)
    runs = plan(sweep)
    done = store.existing()
    todo = [(table, r) for table, r in runs if (r["run"], r["digest"]) not in done]
    write_json(out / "sweep.json", sweep.to_json())
    total, finished = len(runs), len(runs) - len(todo)
    started = time.perf_counter()
    if progress:
        progress(finished, total)
    try:
        if not todo:
            pass
        elif client is None and workers == 0:
            for table, r in todo:
                store.add(run_one(table, r))
                finished += 1
                if progress:
                    progress(finished, total)
        else:
            finished = _run_dask(todo, client, workers, store, progress, finished, total)
    finally:
        store.flush()
    return {"computed": len(todo), "skipped": total - len(todo), "total": total,
            "wall_time_s": time.perf_counter() - started}


def local_cluster(workers: int | None = None):
    """A LocalCluster on loopback: one single-threaded worker process per core."""
    import os

    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0", scheduler_port=0)
    return Client(cluster)


def _run_dask(todo, client, workers, store, progress, finished, total) -> int:
    from dask.distributed import as_completed

    own = client is None
    if own:
        client = local_cluster(workers)
    try:
        futures = [client.submit(run_one, table, r, key=f"mobman-run-{r['run']}-{r['digest']}", pure=False)
                   for table, r in todo]
        try:
            for future in as_completed(futures):
                store.add(future.result())
                finished += 1
                if progress:
                    progress(finished, total)
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        if own:
            close_cluster(client)
    return finished


def close_cluster(client) -> None:
    """Close a client and the LocalCluster it drives, without the workers'
    connection-closed chatter that the shutdown logs."""
    import logging

    cluster = client.cluster
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        client.close()
        cluster.close()
    finally:
        quiet.setLevel(level)
