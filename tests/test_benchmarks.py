"""Smoke tests: the benchmarks run and write their tables (no timing is asserted)."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from twins import needs_mujoco, require_core

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_runs_and_writes_its_table(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "benchmark.json").read_text())
    assert summary["floor_closed_loop_step_us"] > 0
    assert {row["quantity"] for row in summary["rows"]} >= {"plant step (RKMK4, 1 ms)", "forward reduced dynamics"}
    assert [row["nv"] for row in summary["scaling"]] == [7, 9, 13, 21, 12]
    assert summary["agreement_with_plain"]["max_abs_state_difference"] < 1e-9
    assert "| quantity |" in (tmp_path / "benchmark.md").read_text() and "| quantity |" in done.stdout


@needs_mujoco
def test_the_mujoco_benchmark_runs_and_writes_its_table(tmp_path):
    require_core()
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "mujoco_cost.py"), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "mujoco.json").read_text())
    costs = summary["per_sample_us"]
    assert costs["mj_step"] > 0 and costs["mujoco_compiled_controller"] > costs["mj_step"]
    assert summary["run_backends"] == {"mujoco": "python", "rolling_compiled": "compiled"}
    assert len(summary["rows"]) == 8 and "| per control sample (1 ms) |" in done.stdout


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("crocoddyl") is None and os.environ.get("MOBMAN_PIN_REQUIRE_MPC") != "1",
    reason="crocoddyl is not installed (pip install 'mobman_pin[mpc]'); MOBMAN_PIN_REQUIRE_MPC=1 fails instead",
)
def test_the_mpc_benchmark_prints_the_update_time():
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "mpc.py"), "--quick"], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith(("| paper robot |", "| TIAGo"))]
    assert len(rows) == 2
    for row in rows:
        update_ms = float(row.split("|")[3].split("(")[0])
        assert update_ms > 0.0
