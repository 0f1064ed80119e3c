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
    assert "mobman_pin/compiled/bridge.py" in names and "mobman_pin/urdf/mobile_manipulator.urdf" in names
    # no extension module (the type stub, _core.pyi, ships in every wheel)
    assert not any(Path(n).name.startswith("_core.") and Path(n).suffix in (".so", ".pyd") for n in names)
    assert "mobman_pin/_core.pyi" in names


def test_ci_runs_the_readmes_test_line_verbatim():
    """The README starts with the two command lines; .ci/run runs the second
    one as written (after the system packages the tests need)."""
    readme = (ROOT / "README.md").read_text().split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    assert len(readme) == 2 and readme[0].startswith("pip install '.[all]'")
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert readme[1] in ci


def test_an_editable_install_without_a_compiler_holds_no_core(tmp_path):
    """``pip install -e .`` without a compiler: the override retries without
    CMake, and the editable wheel's import redirect maps no ``_core``."""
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
    build = "from scikit_build_core.build import build_editable; print(build_editable(__import__('sys').argv[1]))"
    done = subprocess.run(
        [sys.executable, "-c", build, str(tmp_path / "wheels")],
        cwd=source,
        capture_output=True,
        text=True,
        env={**os.environ, "CXX": str(tmp_path / "no-such-compiler")},
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "retrying due to override" in done.stdout + done.stderr
    (wheel,) = (tmp_path / "wheels").glob("mobman_pin-*.whl")
    assert wheel.name.endswith("-py3-none-any.whl")
    archive = zipfile.ZipFile(wheel)
    (redirect,) = [n for n in archive.namelist() if n.startswith("_editable") and n.endswith(".py")]
    text = archive.read(redirect).decode()
    assert str(source / "mobman_pin" / "compiled" / "bridge.py") in text and "mobman_pin._core" not in text


class _Refusing:
    """A finder that answers the import of ``mobman_pin._core`` with ``error``."""

    def __init__(self, error):
        self.error = error

    def find_spec(self, name, path=None, target=None):
        if name == "mobman_pin._core":
            raise self.error
        return None


@pytest.fixture
def fresh_core_import(monkeypatch):
    """``core._load`` imports ``mobman_pin._core`` anew, through the finder it is given."""
    import mobman_pin
    from mobman_pin.compiled import bridge as core

    monkeypatch.delattr(mobman_pin, "_core", raising=False)
    monkeypatch.delitem(sys.modules, "mobman_pin._core", raising=False)
    monkeypatch.delenv(core.CORE_ENV, raising=False)

    def load(finder):
        monkeypatch.setattr(sys, "meta_path", [finder, *sys.meta_path])
        return core._load()

    return load


def test_the_core_is_imported_from_the_package_only(fresh_core_import, monkeypatch):
    """No other copy of mobman_pin on sys.path is searched for a ``_core``
    (one installed elsewhere is only named: tests/test_core_status.py)."""
    from mobman_pin.compiled import bridge as core

    monkeypatch.setattr(core, "shadowed_core", lambda *args, **kwargs: None)
    error = ModuleNotFoundError("No module named 'mobman_pin._core'", name="mobman_pin._core")
    assert fresh_core_import(_Refusing(error)) == (
        None,
        f"not built ({core.BUILD_HINT} builds it where a C++ compiler is present)",
    )


def test_a_failed_editable_rebuild_is_one_reason(fresh_core_import):
    error = subprocess.CalledProcessError(1, ["cmake", "--build", "."])
    assert fresh_core_import(_Refusing(error)) == (
        None,
        "the editable install's rebuild failed (cmake --build . exited with 1)",
    )


def test_a_core_built_from_other_sources_is_not_used(fresh_core_import):
    import importlib.machinery

    from mobman_pin.compiled import bridge as core
    from mobman_pin.results import result as results

    if core._source_digest() is None:
        pytest.skip("not a source checkout")

    class Stale:
        def find_spec(self, name, path=None, target=None):
            if name != "mobman_pin._core":
                return None
            return importlib.machinery.ModuleSpec(name, self)

        def create_module(self, spec):
            return None

        def exec_module(self, module):
            module.SOURCE_DIGEST = "0" * 64
            module.SERIES = list(results.SERIES)

    assert fresh_core_import(Stale()) == (
        None,
        f"built from other sources than cpp/ holds now: rebuild it with {core.REBUILD_HINT}",
    )


def test_the_core_can_be_turned_off(fresh_core_import, monkeypatch):
    from mobman_pin.compiled import bridge as core

    monkeypatch.setenv(core.CORE_ENV, "off")
    assert fresh_core_import(_Refusing(AssertionError("not imported"))) == (None, f"turned off by {core.CORE_ENV}=off")
