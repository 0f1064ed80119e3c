"""Only regular files: a FIFO, a device or a folder where the package reads
or writes a file is refused in one line saying what it is, at once.

Opening a FIFO to read waits for a writer, forever; a hung command ignored
Ctrl-C and SIGTERM, blocked in the kernel. Every reader goes through
``mobman_pin.common.files`` (checked with ``os.stat``, opened with
``O_NONBLOCK``, checked again on the descriptor), so every test here ends
within seconds; each has a timeout in case one does not.
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
from refusals import assert_one_error_line

import mobman_pin as mp
from mobman_pin.cli import main
from mobman_pin.common.files import open_regular, read_regular, regular_file
from mobman_pin.common.locks import LOCK_FILE
from mobman_pin.exceptions import FileKindError
from mobman_pin.results.result import SimulationResult, atomic_write

ROOT = Path(__file__).resolve().parents[1]
SHORT = 'name = "short"\nduration = 0.05\n'
SWEEP = 'name = "s"\nscenario = "paper_impact"\nsamples = 1\n[set]\n"duration" = 0.05\n'

pytestmark = pytest.mark.timeout(30)


def fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def refused(capsys, argv, pattern):
    return assert_one_error_line(main(argv), capsys.readouterr().err, pattern)


# ------------------------------------------------------------- the one check
@pytest.mark.parametrize(
    "make, kind",
    [
        (lambda p: fifo(p), "a FIFO"),
        (lambda p: p.mkdir(), "a folder"),
        (lambda p: p.symlink_to("/dev/null"), "a character device"),
    ],
    ids=["fifo", "folder", "device"],
)
def test_what_is_not_a_regular_file_is_named_for_what_it_is(tmp_path, make, kind):
    path = tmp_path / "thing"
    make(path)
    for check in (regular_file, open_regular, read_regular):
        with pytest.raises(FileKindError, match=rf"^URDF {path} is {kind}, not a regular file$") as info:
            check(path, "URDF")
        assert info.value.kind == kind and info.value.path == path
    with pytest.raises(FileKindError, match=r"does not exist$"):
        read_regular(tmp_path / "none", "URDF")
    (tmp_path / "file").write_bytes(b"text")
    assert read_regular(tmp_path / "file", "URDF") == b"text"


# -------------------------------------------------------------- what is read
def test_a_urdf_that_is_a_fifo_a_folder_or_a_device_says_so(tmp_path, capsys):
    fifo(tmp_path / "fifo.urdf")
    (tmp_path / "folder.urdf").mkdir()
    for path, kind in [
        (tmp_path / "fifo.urdf", "a FIFO"),
        (tmp_path / "folder.urdf", "a folder"),
        ("/dev/null", "a character device"),
    ]:
        refused(capsys, ["info", "--urdf", str(path)], rf"URDF {path}: is {kind}, not a regular file$")
        with pytest.raises(mp.URDFError, match=rf"is {kind}, not a regular file"):
            mp.MobileManipulator.from_urdf(path)


def test_a_scenario_that_names_a_fifo_urdf_says_so(tmp_path, capsys):
    fifo(tmp_path / "robot.urdf")
    (tmp_path / "s.toml").write_text(SHORT + '[robot]\nurdf = "robot.urdf"\n')
    refused(
        capsys,
        ["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--quiet"],
        r"robot.urdf: is a FIFO, not a regular file",
    )


def test_a_scenario_or_sweep_file_that_is_a_fifo_says_so(tmp_path, capsys):
    toml = fifo(tmp_path / "s.toml")
    refused(capsys, ["simulate", str(toml), "--quiet"], rf"scenario file {toml} is a FIFO, not a regular file$")
    refused(
        capsys,
        ["sweep", str(toml), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"],
        rf"sweep file {toml} is a FIFO, not a regular file$",
    )
    (tmp_path / "base").mkdir()
    base = fifo(tmp_path / "base" / "b.toml")
    (tmp_path / "w.toml").write_text(SWEEP.replace('"paper_impact"', f'"{base}"'))
    refused(
        capsys,
        ["sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"],
        r"b.toml is a FIFO, not a regular file",
    )


def test_a_result_file_that_is_a_fifo_says_so(tmp_path, capsys):
    npz = fifo(tmp_path / "run.npz")
    refused(
        capsys,
        ["animate", "--result", str(npz), "--html", str(tmp_path / "x.html"), "--quiet"],
        rf"result file {npz} is a FIFO, not a regular file$",
    )
    with pytest.raises(FileKindError, match="is a FIFO"):
        SimulationResult.load(npz)


def test_a_mesh_that_is_a_fifo_or_a_folder_is_not_drawn_and_named(tmp_path):
    pytest.importorskip("meshcat")
    from mobman_pin.viewer.scene import Scene

    box = '<geometry><box size="0.46 0.28 0.10"/></geometry>'
    text = mp.paper_robot_urdf().read_text()
    for name, make, kind in [("platform.stl", fifo, "a FIFO"), ("platform.obj", Path.mkdir, "a folder")]:
        folder = tmp_path / name.replace(".", "_")
        folder.mkdir()
        make(folder / name)
        (folder / "robot.urdf").write_text(text.replace(box, f'<geometry><mesh filename="{name}"/></geometry>', 1))
        scene = Scene(mp.MobileManipulator.from_urdf(folder / "robot.urdf"))
        assert scene.undrawn == [(name, f"is {kind}, not a regular file")]


def test_a_docs_include_source_that_is_a_fifo_says_so(tmp_path):
    spec = importlib.util.spec_from_file_location("includes", ROOT / "docs" / "includes.py")
    includes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(includes)
    with pytest.raises(includes.IncludeError, match=r"results.md: cannot be read as text: it is a FIFO"):
        includes.read_text(fifo(tmp_path / "results.md"), "results.md")


# ------------------------------------------------------------- a sweep folder
@pytest.fixture
def done(tmp_path, capsys):
    """A real folder of a finished one-run sweep."""
    (tmp_path / "sw.toml").write_text(SWEEP)
    folder = tmp_path / "fold"
    argv = ["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--no-worst", "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    return folder


def test_sweep_report_on_a_fifo_part_ends_at_once_in_one_line(done):
    """A FIFO among a folder's parts hung ``mobman sweep-report`` (Ctrl-C
    and SIGTERM did not stop it); in a real process it is one line, exit 2."""
    part = fifo(done / "rows" / "part-00001-000001.parquet")
    try:
        ended = subprocess.run(
            [sys.executable, "-m", "mobman_pin", "sweep-report", str(done), "--no-worst"],
            capture_output=True,
            text=True,
            timeout=25,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("mobman sweep-report waited on the FIFO part")
    assert_one_error_line(ended.returncode, ended.stderr, rf"row part {part} is a FIFO, not a regular file$")
    assert not (done / LOCK_FILE).exists()


@pytest.mark.parametrize("entry", ["sweep.json", "rows/part-00000-000000.parquet"])
def test_a_sweep_folder_entry_that_is_a_fifo_or_a_folder_says_so(done, capsys, entry):
    path = done / entry
    for make, kind in [(fifo, "a FIFO"), (Path.mkdir, "a folder")]:
        if path.is_dir():
            path.rmdir()
        else:
            path.unlink()
        make(path)
        refused(capsys, ["sweep-report", str(done), "--no-worst"], rf"{path} is {kind}, not a regular file$")


def test_a_lock_file_that_is_a_fifo_says_so(done, capsys, tmp_path):
    lock = fifo(done / LOCK_FILE)
    refused(
        capsys,
        ["sweep", str(tmp_path / "sw.toml"), "--out", str(done), "--workers", "0", "--quiet"],
        rf"lock file {lock} is a FIFO, not a regular file$",
    )
    refused(
        capsys,
        ["simulate", "paper_impact", "--set", "duration=0.05", "--out", str(done), "--quiet"],
        rf"lock file {lock} is a FIFO, not a regular file$",
    )
    assert lock.exists()  # someone's: left as it is


# -------------------------------------------------------------- what is written
def test_an_output_folder_that_is_a_fifo_says_so(tmp_path, capsys):
    out = fifo(tmp_path / "out")
    refused(
        capsys,
        ["simulate", "paper_impact", "--set", "duration=0.05", "--out", str(out), "--quiet"],
        rf"output folder {out} is a FIFO, not a folder$",
    )


def test_a_fifo_where_a_run_file_goes_is_refused_and_left(tmp_path):
    from test_hostile_files import small_result

    from mobman_pin.scenario.experiment import save_run

    csv = fifo(tmp_path / "run.csv")
    with pytest.raises(
        mp.MobmanError, match=rf"{csv} is a FIFO, not a regular file; move it to save the run 'run' here"
    ):
        save_run(small_result(), tmp_path, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    with pytest.raises(FileKindError, match=rf"output file {csv} is a FIFO, not a regular file$"):
        atomic_write(csv, lambda handle: handle.write("x"), binary=False)
    assert Path(csv).exists() and not Path(csv).is_file()
