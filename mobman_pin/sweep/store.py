"""A sweep's folder: its rows (Parquet parts, :class:`RowStore`,
:func:`read_rows`), its description and identity (``sweep.json``,
:func:`read_sweep`, :func:`claim`) and its lock (:func:`locked`).

Rows are written to ``DIR/rows/part-*.parquet`` in batches as runs complete,
each part atomically; a run is keyed by its index and the hash of its
resolved scenario, so running the same sweep into the same folder again
computes only the missing runs. A folder holds one sweep: ``DIR/sweep.json``
records it with its identity (a digest of its resolved description), a sweep
whose identity differs is refused, and ``DIR/mobman.lock`` is held
(``fcntl.flock``, :mod:`mobman_pin.common.locks`) while a sweep runs in it
or its report is written, and removed after. Every file of the folder is
read only if it is a regular file (a FIFO given as a part would make the
reader wait forever: :mod:`mobman_pin.common.files`).
"""

from __future__ import annotations

import io
import json
import math
import os
import time
from pathlib import Path

from ..common.budget import check_memory
from ..common.files import folder as check_folder
from ..common.files import open_regular, read_regular, regular_file
from ..common.interrupts import deferred
from ..common.locks import LOCK_FILE as LOCK_FILE  # the sweep API names it
from ..common.locks import locked as folder_lock
from ..common.validation import file_name
from ..exceptions import MobmanError
from ..results.result import atomic_write, write_json
from .spec import PARAMETER_BYTES, ROW_BYTES, Sweep, row_value

#: Rows are flushed to a Parquet part at least this often [s] and every this many runs.
FLUSH_SECONDS: float = 5.0
FLUSH_ROWS: int = 50

#: Metric columns of a row (from the run's TrackingMetrics), [m] and [N m].
METRICS = ("max_abs_e", "max_abs_ex", "max_abs_ey", "rms_norm", "torque_noise", "peak_tau")

#: A row's statuses: completed in health, completed beyond a health limit
#: (:mod:`mobman_pin.results.health`), stopped by the divergence rules, refused.
STATUSES = ("ok", "degraded", "diverged", "error")

#: The statuses of a run that completed (its metrics are over the whole window).
COMPLETED = ("ok", "degraded")

#: Health columns of a row (:class:`~mobman_pin.results.health.Health`), NaN
#: where the run cannot have them: max |e_z| [m] (NaN for a planar task),
#: the share of samples with torques commanded beyond the actuators' limits,
#: the largest friction coefficient a wheel needs (rolling plant), the
#: smallest normal load [N], the fastest wheel slip [m/s] (MuJoCo).
HEALTH_COLUMNS = ("max_abs_ez", "saturated_share", "peak_mu", "min_normal_load", "max_slip_speed")

#: Every column of a row but the parameters, with the kind of value it holds.
ROW_COLUMNS = {
    "run": "int",
    "sample": "int",
    "variant": "text",
    "digest": "text",
    "backend": "text",
    "status": "text",
    "status_reason": "text",
    "message": "text",
    **{m: "number" for m in METRICS},
    **{m: "number" for m in HEALTH_COLUMNS},
    "wall_time_s": "number",
}

#: The folder's description of its sweep (the lock a running sweep holds is
#: :data:`LOCK_FILE`, every output folder's).
SWEEP_FILE = "sweep.json"


def own(path: Path, what: str) -> Path:
    """``path``, an entry of a sweep folder, if it is no symbolic link: a
    folder may come from someone else, and a link in it (``rows/``,
    ``worst/``, a part, ``sweep.json``, the lock) would make the package
    read or write elsewhere.

    Raises:
        MobmanError: It is a link (naming where it points).
    """
    if path.is_symlink():
        raise MobmanError(
            f"{path} is a symbolic link (to {os.readlink(path)}): a sweep folder's {what} must be "
            "its own, not a link elsewhere"
        )
    return path


# ------------------------------------------------------------------- tables
class RowStore:
    """The sweep's table in ``folder/rows``: Parquet parts written atomically."""

    def __init__(self, folder: Path, sweep: Sweep):
        self.sweep = sweep
        self.folder = check_folder(own(Path(folder) / "rows", "rows folder"), "rows folder")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.pending: list[dict] = []
        self.last_flush = time.monotonic()

    def existing(self) -> dict[tuple[int, str], dict]:
        """Completed rows already on disk, keyed by (run, digest)."""
        return {(r["run"], r["digest"]): r for r in read_rows(self.folder.parent, self.sweep)}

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


def read_rows(folder: str | Path, sweep: Sweep | None = None) -> list[dict]:
    """Every row of a sweep folder, one per run (the last written wins), by
    run index, checked against the sweep's own plan (``sweep``, or the one
    the folder's sweep.json describes).

    Before any part is read, the parts are estimated by every dimension
    their footers declare (:func:`_check_rows_size`) and their columns
    must be the sweep's (:func:`row_columns`); each part's columns' types
    are checked (:data:`ROW_COLUMNS`), each variant name is checked as a
    file name here, where it is read (the report names files after it), and
    each row must be the run its plan derives (:func:`check_rows`).

    Raises:
        MobmanError: A part that is not a sweep table or not this sweep's, a
            variant that is not a file name, a row its plan does not derive.
    """
    import pyarrow as pa

    folder = Path(folder)
    rows_folder = check_folder(own(folder / "rows", "rows folder"), "rows folder")
    parts = [regular_file(own(p, "row part"), "row part") for p in sorted(rows_folder.glob("part-*.parquet"))]
    if not parts:
        return []
    if sweep is None:
        sweep = read_sweep(folder)
    _check_rows_size(rows_folder, parts, row_columns(sweep))
    tables = [_read_part(p) for p in parts]
    try:
        table = pa.concat_tables(tables, promote_options="default")
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise MobmanError(f"{rows_folder} holds parts that are not one sweep table: {exc}") from exc
    rows = {}
    for row in table.to_pylist():
        rows[row["run"]] = row
    for variant in dict.fromkeys(r["variant"] for r in rows.values()):
        file_name(f"{rows_folder}: variant", variant)
    ordered = [rows[k] for k in sorted(rows)]
    check_rows(ordered, sweep, folder)
    return ordered


def row_columns(sweep: Sweep) -> list[str]:
    """The columns of a row of ``sweep``: :data:`ROW_COLUMNS` and one
    ``param.KEY`` per swept key."""
    return [*ROW_COLUMNS, *(f"param.{key}" for key in sweep.swept_keys)]


def check_rows(rows: list[dict], sweep: Sweep, folder: Path) -> None:
    """Rows that are this sweep's, as its plan derives them: each run one of
    its runs, with the sample and variant its index implies (run r is sample
    r // V of variant r % V), the parameters its sample draws, and a
    completed run's metrics finite and not negative (a folder may come from
    someone else; its numbers go into the report).

    Raises:
        MobmanError: The first row that is not, naming its run and column.
    """
    names = list(sweep.variants)
    for row in rows:
        run = row["run"]
        if not 0 <= run < sweep.n_runs:
            raise MobmanError(
                f"{folder}/rows holds run {run}, which sweep {sweep.name!r} does not have "
                f"(runs 0 to {sweep.n_runs - 1})"
            )
        sample, variant = divmod(run, len(names))
        if row["sample"] != sample or row["variant"] != names[variant]:
            raise MobmanError(
                f"{folder}/rows: run {run} is recorded as sample {row['sample']} of variant "
                f"{row['variant']!r}; in sweep {sweep.name!r} it is sample {sample} of {names[variant]!r}"
            )
        planned = sweep.planned(run)[1]["parameters"]
        for key, value in planned.items():
            found, expected = row[f"param.{key}"], row_value(value)
            if not _same(found, expected):
                raise MobmanError(
                    f"{folder}/rows: run {run} is recorded with {key} = {found!r:.80}; in sweep "
                    f"{sweep.name!r} its sample {sample} draws {expected!r:.80}"
                )
        if row["status"] in COMPLETED:
            bad = next((m for m in METRICS if not (math.isfinite(row[m]) and row[m] >= 0)), None)
            if bad is not None:
                raise MobmanError(
                    f"{folder}/rows: run {run} completed with {bad} = {row[bad]!r}; a completed "
                    "run's metrics are finite and not negative"
                )


def _same(found, expected) -> bool:
    """A parameter read back equals the one planned (NaN equal to NaN, 1 to 1.0; True only to True)."""
    if isinstance(found, bool) or isinstance(expected, bool):
        return isinstance(found, bool) and isinstance(expected, bool) and found == expected
    if isinstance(found, float) and isinstance(expected, float) and math.isnan(found) and math.isnan(expected):
        return True
    return bool(found == expected)


#: Memory of reading one column of a part [bytes], per row group (measured:
#: pyarrow's read_table of a one-row part, 10 kB a column at 20,000 columns;
#: rounded up), and of decoding a footer, per byte of it (measured: 53 MB
#: for a footer of 3.8 MB; rounded up).
COLUMN_BYTES: int = 16 * 2**10
FOOTER_FACTOR: int = 16


def _check_rows_size(rows_folder: Path, parts: list[Path], columns: list[str]) -> None:
    """The parts, estimated by every dimension before any is read: each
    footer by its length (the file's last 8 bytes), then the rows, the
    columns and the row groups it declares (read alone) fit the memory
    budget as the report holds them (a few KB of zstd can declare millions
    of identical rows, a footer hundreds of thousands of columns); then
    every part's columns must be the sweep's (``columns``).

    Raises:
        MemoryBudgetError: The estimate exceeds the budget.
        MobmanError: A part that is not Parquet, or has a column the sweep's rows do not.
    """
    import pyarrow.parquet as pq

    footers = 0
    for path in parts:
        size = path.stat().st_size
        try:
            with open_regular(path, "row part") as handle:
                handle.seek(max(size - 8, 0))
                tail = handle.read(8)
        except OSError as exc:
            raise MobmanError(f"{path} cannot be read: {exc.strerror or exc}") from None
        if len(tail) < 8 or tail[4:] != b"PAR1" or int.from_bytes(tail[:4], "little") > size - 12:
            raise MobmanError(f"{path} is not a sweep table: not a Parquet file")
        footers += int.from_bytes(tail[:4], "little")
    check_memory(
        f"the footers of the {len(parts)} parts of {rows_folder}",
        footers * FOOTER_FACTOR,
        "these parts declare more than a sweep's rows: check where they came from",
    )
    rows = read = 0
    names: dict[str, None] = {}
    schemas = []
    for path in parts:
        try:
            with open_regular(path, "row part") as handle:
                metadata = pq.ParquetFile(handle).metadata
                found = [metadata.schema.column(i).name for i in range(metadata.num_columns)]
        except MobmanError:
            raise
        except Exception as exc:  # pyarrow raises many kinds for a damaged file
            raise MobmanError(f"{path} is not a sweep table: {exc}") from exc
        rows += metadata.num_rows
        read += metadata.num_columns * max(metadata.num_row_groups, 1) * COLUMN_BYTES
        names.update(dict.fromkeys(found))
        schemas.append((path, found))
    parameters = max(len(names) - len(ROW_COLUMNS), 0)
    check_memory(
        f"the {rows} rows of {rows_folder} ({len(names)} columns, {len(parts)} parts)",
        read + rows * (ROW_BYTES + PARAMETER_BYTES * parameters),
        "these parts declare more rows or columns than a sweep folder of this size can hold: check where it came from",
    )
    allowed = set(columns)
    for path, found in schemas:
        missing = next((name for name in columns if name not in found), None)
        if missing is not None:
            raise MobmanError(f"{path} is not a sweep table: no column {missing!r}")
        extra = next((name for name in found if name not in allowed), None)
        if extra is not None:
            raise MobmanError(
                f"{path} is not this sweep's table: it has a column {extra!r:.80}, which the sweep's rows "
                f"do not (they have {', '.join(columns[len(ROW_COLUMNS) :]) or 'no parameter'} beside the rest)"
            )


_KINDS = {"int": ("a whole number", "is_integer"), "text": ("text", "is_string"), "number": ("a number", "is_floating")}


def _read_part(path: Path):
    """One Parquet part, with the columns and types of a sweep's rows."""
    import pyarrow.parquet as pq
    import pyarrow.types as types

    try:
        with open_regular(path, "row part") as handle:
            table = pq.read_table(handle)
    except MobmanError:
        raise
    except Exception as exc:  # pyarrow raises many kinds for a damaged file
        raise MobmanError(f"{path} is not a sweep table: {exc}") from exc
    for column, kind in ROW_COLUMNS.items():
        if column not in table.schema.names:
            raise MobmanError(f"{path} is not a sweep table: no column {column!r}")
        found = table.schema.field(column).type
        label, check = _KINDS[kind]
        if not getattr(types, check)(found):
            raise MobmanError(f"{path} is not a sweep table: column {column!r} is {found}, expected {label}")
        if table.column(column).null_count:
            raise MobmanError(f"{path} is not a sweep table: column {column!r} has empty cells")
    return table


# ------------------------------------------------------------------ folders
def read_sweep(folder: str | Path) -> Sweep:
    """The sweep described by a folder's sweep.json, checked as a sweep file
    is (its name and its variants' names as file names, every number).

    Raises:
        MobmanError: No sweep.json, or one that is not JSON or not a sweep's.
    """
    path = own(Path(folder) / SWEEP_FILE, SWEEP_FILE)
    if not os.path.lexists(path):
        raise MobmanError(f"{folder} holds no sweep: {path} is missing (run mobman sweep first)")
    try:
        info = json.loads(read_regular(path, "sweep description").decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise MobmanError(f"{path} is not JSON: {exc}") from None
    if not isinstance(info, dict):
        raise MobmanError(f"{path} is not a sweep description: not a JSON object")
    try:
        return Sweep.from_json(info)
    except MobmanError as exc:
        raise MobmanError(f"{path} is not a sweep description: {exc}") from None


def locked(folder: str | Path, activity: str = "a sweep"):
    """Hold the exclusive lock of a sweep folder for the block
    (:func:`mobman_pin.common.locks.locked`: ``fcntl.flock`` on
    :data:`LOCK_FILE` in it, with the holder's pid, removed when the block
    ends); in one process the lock is re-entrant.

    Raises:
        FolderInUseError: Another process holds it (its pid named).
        MobmanError: The lock file is a link, or not a regular file.
    """
    return folder_lock(folder, activity)


def claim(folder: Path, sweep: Sweep) -> None:
    """Make ``folder`` this sweep's: record it in a new folder, or check
    that the sweep the folder records is this one (same identity).

    Raises:
        MobmanError: The folder holds another sweep, or rows without a sweep.json.
    """
    if os.path.lexists(folder / SWEEP_FILE):
        found = read_sweep(folder)
        if found.identity != sweep.identity:
            edited = [
                urdf for urdf, digest in (sweep.urdfs or {}).items() if (found.urdfs or {}).get(urdf, digest) != digest
            ]
            why = (
                f": the URDF {edited[0] or 'of the paper robot'} has changed since its runs (SHA-256 "
                f"{(found.urdfs or {})[edited[0]][:12] or 'unreadable'} then, "
                f"{(sweep.urdfs or {})[edited[0]][:12] or 'unreadable'} now), and its rows are of the robot before"
                if edited
                else ""
            )
            raise MobmanError(
                f"{folder} holds sweep {found.name!r} ({found.identity}), not this one, "
                f"{sweep.name!r} ({sweep.identity}){why}: give another folder"
            )
    elif any((folder / "rows").glob("part-*.parquet")):
        raise MobmanError(f"{folder}/rows holds rows but {folder} has no {SWEEP_FILE}: not a sweep to resume")
    else:
        write_json(folder / SWEEP_FILE, sweep.to_json())
