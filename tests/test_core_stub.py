"""The compiled core's type stub (mobman_pin/_core.pyi) is nanobind's stubgen
of the built module, so mypy checks every call the bridge makes into it
(mobman_pin/compiled/bridge.py imports ``_core`` by name for that): a
binding changed in cpp/bindings.cpp without regenerating the stub fails
here, with the command that regenerates it."""

import subprocess
import sys
from pathlib import Path

import pytest
from twins import require_core  # fails rather than skips without the core under MOBMAN_PIN_REQUIRE_CORE=1

STUB = Path(__file__).resolve().parents[1] / "mobman_pin" / "_core.pyi"
REGENERATE = "python -m nanobind.stubgen -m mobman_pin._core -o mobman_pin/_core.pyi"

require_core()


def test_the_stub_is_the_built_modules(tmp_path):
    pytest.importorskip("nanobind.stubgen")
    fresh = tmp_path / "_core.pyi"
    done = subprocess.run(
        [sys.executable, "-m", "nanobind.stubgen", "-m", "mobman_pin._core", "-o", str(fresh)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert fresh.read_text() == STUB.read_text(), f"the stub is not the module's: regenerate it with {REGENERATE}"


def test_mypy_checks_calls_into_the_core(tmp_path):
    """A call with the wrong arguments is a type error against the stub."""
    pytest.importorskip("mypy")
    probe = tmp_path / "probe.py"
    probe.write_text("from mobman_pin import _core\n\n_core.TorqueQP(1, 2)\n")
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--ignore-missing-imports", "--no-incremental", str(probe)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert done.returncode == 1 and 'Too many arguments for "TorqueQP"' in done.stdout, done.stdout
