"""Installation without a C++ compiler gives the pure-Python package.

scikit-build-core's ``if.failed`` override (pyproject.toml) retries a failed
CMake build without CMake; here the compiler is made unusable and the wheel
must still build, without the compiled core, for any platform.
"""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_a_failed_core_build_falls_back_to_the_pure_python_package(tmp_path):
    pytest.importorskip("scikit_build_core")
    if shutil.which("cmake") is None:
        pytest.skip("no cmake on this machine")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    source = tmp_path / "src"
    for name in files.stdout.splitlines():
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    env = {**os.environ, "CXX": str(tmp_path / "no-such-compiler")}
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-build-isolation",
            "--no-deps",
            "-v",
            str(source),
            "-w",
            str(tmp_path / "wheels"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "retrying due to override" in done.stdout + done.stderr
    (wheel,) = (tmp_path / "wheels").glob("mobman_pin-*.whl")
    assert wheel.name.endswith("-py3-none-any.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "mobman_pin/core.py" in names and "mobman_pin/urdf/mobile_manipulator.urdf" in names
    assert not any(Path(n).name.startswith("_core.") for n in names)


def test_ci_runs_the_readmes_test_line_verbatim():
    """The README starts with the two command lines; .ci/run runs the second
    one as written (after the system packages the tests need)."""
    readme = (ROOT / "README.md").read_text().split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    assert len(readme) == 2 and readme[0].startswith("pip install '.[all]'")
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert readme[1] in ci
