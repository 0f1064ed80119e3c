"""Wall time of the whole reproduction: ``mobman reproduce`` serially and on worker processes, in one run.

    python benchmarks/reproduce.py                      # --workers 1,2: the full reproduction twice
    python benchmarks/reproduce.py --quick              # 1 s runs, no MuJoCo section, no tuning studies

Runs ``python -m mobman_pin reproduce --out TMP --quiet --no-html --workers W``
end to end in a new process for each W of ``--workers`` in turn (the
reproduction a user types, its processes' start-up included), and prints
each one's wall time, the CPU time of the command and its workers
(``RUSAGE_CHILDREN``), the 1-minute load average before and after it
(``os.getloadavg()``: the machine is shared, and a load above its cores
slows every run), the speed-up against the first, and whether the tables
each wrote (results.md and tuning.md, the wall-time line aside) are byte for
byte those of the first. The loop the runs take (the compiled core, or the
Python loop where it is not built) is printed too.
Writes benchmarks/results/reproduce.json and reproduce.md (or --out);
``--keep DIR`` keeps each reproduction's folder there (DIR/workers_W), so
that the timed run's tables and figures can be committed as they are.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mobman_pin.results.result import atomic_write, write_json
from mobman_pin.sim.engine import loop_status

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["--set", "duration=1.0", "--no-mujoco", "--no-tuning"]


def without_wall_times(text: str) -> str:
    """Markdown without its wall-time line and its tables' wall-time columns
    (a header cell naming "wall time"): what two reproductions share to the digit."""
    text = re.sub(r"^Wall time .* s\.$", "", text, flags=re.M)
    lines, drop = [], []
    for line in text.splitlines():
        if not line.startswith("|"):
            drop = []
        else:
            cells = line.strip().strip("|").split(" | ")
            if not drop and any("wall time" in c.lower() for c in cells):
                drop = [i for i, c in enumerate(cells) if "wall time" in c.lower()]
            line = " | ".join(c for i, c in enumerate(cells) if i not in drop)
        lines.append(line)
    return "\n".join(lines)


def tables(folder: Path) -> str:
    """The tables a reproduction wrote (:func:`without_wall_times`)."""
    tuning = folder / "tuning.md"
    return without_wall_times((folder / "results.md").read_text() + (tuning.read_text() if tuning.exists() else ""))


def reproduce(workers: int, extra: list[str], folder: Path) -> dict:
    """One ``mobman reproduce`` in a new process: its wall and CPU time, the load around it."""
    command = [sys.executable, "-m", "mobman_pin", "reproduce", "--out", str(folder), "--quiet", "--no-html"]
    command += ["--workers", str(workers), *extra]
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} exited with {done.returncode}: {done.stderr.strip()[-2000:]}")
    return {
        "workers": workers,
        "wall_s": wall,
        "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "load_before": load,
        "load_after": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts, run in turn (default 1,2)")
    parser.add_argument("--quick", action="store_true", help=f"a shortened reproduction ({' '.join(QUICK)})")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results"), help="folder of reproduce.json/.md")
    parser.add_argument("--keep", metavar="DIR", help="keep each reproduction's folder in DIR/workers_W")
    args = parser.parse_args(argv)
    keep = None if args.keep is None else Path(args.keep)
    if keep is not None and keep.exists() and any(keep.iterdir()):
        parser.error(f"--keep {args.keep}: the folder is not empty")
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        parser.error(f"--workers {args.workers!r}: expected comma-separated whole numbers")
    if not counts or min(counts) < 1:
        parser.error(f"--workers {args.workers!r}: expected whole numbers >= 1")
    extra = QUICK if args.quick else []
    loop = loop_status()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        first = None
        for workers in counts:
            folder = Path(scratch) / f"workers_{workers}"
            row = reproduce(workers, extra, folder)
            text = tables(folder)
            first = text if first is None else first
            row["tables_identical_to_first"] = text == first
            rows.append(row)
            if keep is not None:
                shutil.copytree(folder, keep / folder.name)
            load = f"load {row['load_before']:.2f} -> {row['load_after']:.2f}"
            print(f"workers {workers}: {row['wall_s']:.1f} s ({load})", flush=True)
    base = rows[0]["wall_s"]
    summary = {
        "command": "python -m mobman_pin reproduce --out TMP --quiet --no-html --workers W " + " ".join(extra),
        "cores": os.cpu_count(),
        "loop": loop,
        "runs": rows,
    }
    lines = [
        f"`mobman reproduce{' ' + ' '.join(extra) if extra else ''} --no-html`, end to end, in one benchmark run "
        f"on {os.cpu_count()} cores; the loop: {loop.split(' (')[0]}.",
        "",
        "| workers | wall [s] | wall [min] | CPU, command and workers [s] | speed-up | load (1 min) before, after "
        "| tables identical to the first |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['workers']} | {row['wall_s']:.1f} | {row['wall_s'] / 60:.2f} | {row['cpu_s']:.1f} | "
            f"{base / row['wall_s']:.2f} | {row['load_before']:.2f}, {row['load_after']:.2f} | "
            f"{'yes' if row['tables_identical_to_first'] else 'NO'} |"
        )
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    stem = "reproduce_quick" if args.quick else "reproduce"
    write_json(out / f"{stem}.json", summary)
    atomic_write(out / f"{stem}.md", lambda h: h.write(text + "\n"), binary=False)
    return 0 if all(row["tables_identical_to_first"] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
