"""The examples a new user runs first do run."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    "name", ["reduced_model.py", "python_api.py", "own_robot.py", "compiled_core.py", "linearisation.py"]
)
def test_example_runs(name, tmp_path):
    """Each runs from another folder and writes nothing into the source tree."""
    before = set(EXAMPLES.rglob("*"))
    extra = ["--out", str(tmp_path / "out")] if name == "python_api.py" else []
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *extra], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()
    assert set(EXAMPLES.rglob("*")) - before == set()


def test_the_linearisation_finds_the_pd_design(tmp_path):
    """examples/linearisation.py: every eigenvalue of the closed loop on the
    circle is within 1e-5 1/s of the design's prediction (the printed table
    of docs/guide/model.md)."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "linearisation.py")], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ") and "predicted" not in line]
    assert len(rows) == 11
    assert max(float(row.rstrip(" |").rsplit("| ", 1)[1]) for row in rows) < 1e-5
