"""A hostile campaign against ``mobman animate``: URDFs whose meshes point
out of their folder (symlinks, ``..``, ``file://``, ``package://``), result
files that are not runs of the robot they name, and recordings too large to
build. Every case must end in one line naming what was wrong, exit status 2,
no traceback, no page written and nothing written outside the folder."""

import re

import numpy as np
import pytest
from refusals import assert_one_error_line

import mobman_pin as mp
from mobman_pin.cli import main
from mobman_pin.common.budget import BUDGET_ENV
from mobman_pin.results.result import SimulationResult
from mobman_pin.scenario.files import load_scenario, scenario_table, shipped_scenario

pytest.importorskip("meshcat")

SHORT = 'name = "short"\nduration = 0.2\n'

#: The platform's visual box, replaced by the mesh under test.
PLATFORM_BOX = '<geometry><box size="0.46 0.28 0.10"/></geometry>'


def mesh_urdf(path, mesh):
    """The paper robot with its platform drawn from the mesh file ``mesh``."""
    text = mp.paper_robot_urdf().read_text()
    assert PLATFORM_BOX in text
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace(PLATFORM_BOX, f'<geometry><mesh filename="{mesh}"/></geometry>', 1))
    return path


def result_file(path, t, q=None, urdf="", ee=None):
    """A result of the paper robot at rest (or with the given q), whose
    stored scenario names ``urdf``."""
    robot = mp.MobileManipulator.from_urdf()
    scenario = scenario_table(load_scenario(shipped_scenario("paper_impact")))
    scenario["robot"]["urdf"] = str(urdf)
    t = np.asarray(t, dtype=float)
    n, k = len(t), robot.k
    rest = robot.configuration(
        *mp.model.paper.INITIAL_BASE, [*mp.model.paper.INITIAL_WHEELS, *mp.model.paper.INITIAL_ARM]
    )
    q = np.tile(rest, (n, 1)) if q is None else q
    zeros = np.zeros((n, k))
    SimulationResult(
        t=t,
        q=q,
        eta=zeros,
        tau=zeros,
        d=zeros,
        d_hat=zeros,
        y=np.zeros((n, 4)),
        y_des=np.zeros((n, 4)),
        ee=np.zeros((n, 3)) if ee is None else ee,
        ee_des=np.zeros((n, 3)),
        metadata={"scenario": scenario},
    ).save(path)
    return q


def _files(d):
    d.mkdir()
    (d / "s.toml").write_text(SHORT)
    (d / "secret.obj").write_text("v 0 0 0\n")  # beside the robot's folder, not in it
    robot = d / "robot"
    mesh_urdf(robot / "passwd_link.urdf", "platform.stl")
    (robot / "platform.stl").symlink_to("/etc/passwd")
    mesh_urdf(robot / "relative_link.urdf", "inner.obj")
    (robot / "inner.obj").symlink_to("../secret.obj")
    (robot / "etc").symlink_to("/etc")
    mesh_urdf(robot / "folder_link.urdf", "etc/hostname")
    (robot / "loop.stl").symlink_to("loop.stl")
    mesh_urdf(robot / "loop.urdf", "loop.stl")
    for name, mesh in [
        ("climbing", "../secret.obj"),
        ("absolute", "/etc/passwd"),
        ("file_url", "file:///etc/passwd"),
        ("file_url_climbing", "file://../secret.obj"),
        ("package_climbing", "package://../../../../etc/passwd"),
        ("package_path_climbing", "package://example-robot-data/../../../../etc/passwd"),
        ("package_absolute", "package:///etc/passwd"),
        ("package_empty", "package://"),
    ]:
        mesh_urdf(robot / f"{name}.urdf", mesh)
    result_file(d / "hostile_urdf.npz", [0.0, 0.1], urdf=robot / "passwd_link.urdf")
    q = result_file(d / "good.npz", [0.0, 0.1])
    wrong = q.copy()
    wrong[1, 2:4] = [2.0, 0.0]  # the platform's (cos, sin) of norm 2
    result_file(d / "not_unit.npz", [0.0, 0.1], q=wrong)
    wrong = q.copy()
    wrong[1, 0] = np.nan
    result_file(d / "nan_q.npz", [0.0, 0.1], q=wrong)
    result_file(d / "wide_q.npz", [0.0, 0.1], q=np.hstack([q, q[:, :1]]))
    result_file(d / "backwards.npz", [0.0, 0.1, 0.05])
    result_file(d / "repeated_time.npz", [0.0, 0.1, 0.1])
    result_file(d / "nan_time.npz", [0.0, np.nan])
    result_file(d / "empty.npz", np.zeros(0))
    result_file(d / "one_sample.npz", [0.0])
    result_file(d / "flat_ee.npz", [0.0, 0.1], ee=np.zeros((2, 1)))
    result_file(d / "hour.npz", [0.0, 3600.0])
    result_file(d / "ten_minutes.npz", [0.0, 600.0])
    result_file(d / "eon.npz", [0.0, 1e12])
    return d


S = "{d}/s.toml"
H = "{d}/x.html"
URDF = "{d}/robot/"


def urdf_case(label, urdf, message):
    return (label, ["animate", "--scenario", S, "--set", f"robot.urdf={URDF}{urdf}.urdf", "--html", H], message)


def result_case(label, name, message, *more):
    return (label, ["animate", "--result", f"{{d}}/{name}.npz", "--html", H, *more], message)


OUTSIDE = r"outside the folders a file may name paths in"
CASES = [
    # meshes that point out of the URDF's folder tree
    urdf_case(
        "mesh symlinked to /etc/passwd", "passwd_link", r"mesh 'platform.stl' resolves to /etc/passwd, " + OUTSIDE
    ),
    urdf_case(
        "mesh symlinked beside the folder", "relative_link", r"mesh 'inner.obj' resolves to .*/secret.obj, " + OUTSIDE
    ),
    urdf_case(
        "mesh in a symlinked folder", "folder_link", r"mesh 'etc/hostname' resolves to /etc/hostname, " + OUTSIDE
    ),
    urdf_case("mesh climbing out with ..", "climbing", r"mesh '../secret.obj' resolves to .*/secret.obj, " + OUTSIDE),
    urdf_case("mesh by absolute path", "absolute", r"mesh '/etc/passwd' resolves to /etc/passwd, " + OUTSIDE),
    urdf_case("mesh as a file:// URL", "file_url", r"mesh 'file:///etc/passwd' resolves to /etc/passwd, " + OUTSIDE),
    urdf_case(
        "file:// URL climbing out", "file_url_climbing", r"mesh 'file://../secret.obj' resolves to .*/secret.obj"
    ),
    urdf_case("package:// climbing out", "package_climbing", r"mesh 'package://\.\./.*': the package name '\.\.'"),
    urdf_case(
        "package:// path climbing out",
        "package_path_climbing",
        r"mesh 'package://example-robot-data/\.\./.*': its path .* climbs out of the package with '\.\.'",
    ),
    urdf_case(
        "package:// with an absolute path", "package_absolute", r"mesh 'package:///etc/passwd': the package name ''"
    ),
    urdf_case("package:// naming nothing", "package_empty", r"mesh 'package://': the package name ''"),
    urdf_case("mesh in a symlink loop", "loop", r"mesh 'loop.stl' cannot be resolved"),
    result_case("result naming a hostile URDF", "hostile_urdf", r"mesh 'platform.stl' resolves to /etc/passwd"),
    # results that are not runs of the robot they name
    result_case(
        "rotation that is not a unit pair", "not_unit", r"not_unit.npz: q at sample 1 .*\(cos, sin\) = \(2, 0\), norm 2"
    ),
    result_case("non-finite configuration", "nan_q", r"nan_q.npz: q at sample 1 .*must be finite"),
    result_case(
        "configuration of another robot",
        "wide_q",
        r"wide_q.npz: q has 11 columns; the robot's configuration has 10 \(mobile_manipulator\)",
    ),
    result_case(
        "time running backwards", "backwards", r"backwards.npz .*time must increase .*t\[2\] = 0.05 after t\[1\] = 0.1"
    ),
    result_case(
        "time standing still",
        "repeated_time",
        r"repeated_time.npz .*time must increase .*t\[2\] = 0.1 after t\[1\] = 0.1",
    ),
    result_case("time not finite", "nan_time", r"nan_time.npz .*t\[1\] = nan: time must be finite"),
    result_case("no samples", "empty", r"empty.npz holds no samples"),
    result_case("one sample", "one_sample", r"one_sample.npz: 1 sample; a run to animate needs at least 2"),
    result_case("end effector without x and y", "flat_ee", r"flat_ee.npz: ee has 1 columns; expected x, y"),
    # recordings too large to build or to open
    result_case(
        "an hour in one page",
        "hour",
        r"a recording of 3600 s at 30 fps .* would be about .* MB, more than "
        r"the 64.0 MB a recording may hold: lower --fps \(at most \d+ fits\) or animate a shorter run",
    ),
    result_case(
        "ten minutes at 240 fps",
        "ten_minutes",
        r"at 240 fps .*more than the 64.0 MB .*at most \d+ fits",
        "--fps",
        "240",
    ),
    (
        "an hour served live",
        ["animate", "--result", "{d}/hour.npz", "--no-browser-wait"],
        r"a recording of 3600 s at 30 fps .*more than the 64.0 MB",
    ),
    result_case(
        "an eon",
        "eon",
        r"a recording of 1e\+12 s at 30 fps .* would take about .*, more than the memory budget "
        r"of 4.0 GB \(set by MOBMAN_PIN_MEMORY_BUDGET\): lower --fps or animate a shorter run",
    ),
]


@pytest.mark.parametrize("label, argv, message", CASES, ids=[c[0] for c in CASES])
def test_hostile_animate_gets_one_line_and_exit_2(label, argv, message, tmp_path, capsys, monkeypatch):
    folder = _files(tmp_path / "case")
    monkeypatch.chdir(folder)
    monkeypatch.setenv(BUDGET_ENV, "4G")
    args = [a.format(d=folder) for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    inside = sorted(p.name for p in folder.iterdir())
    status = main(args + ["--quiet"])
    captured = capsys.readouterr()
    assert_one_error_line(status, captured.err, message, label)
    assert "Meshcat: open" not in captured.out  # no server was started
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written beside the folder
    assert sorted(p.name for p in folder.iterdir()) == inside  # no page, no temporary file


def test_the_campaign_is_large_enough():
    assert len(CASES) >= 20


def test_a_good_result_still_plays(tmp_path, capsys, monkeypatch):
    """The campaign's own files are sound: the good result is recorded."""
    folder = _files(tmp_path / "case")
    monkeypatch.chdir(folder)
    assert main(["animate", "--result", str(folder / "good.npz"), "--html", str(folder / "x.html"), "--quiet"]) == 0
    assert (folder / "x.html").stat().st_size > 0
    assert capsys.readouterr().err == ""


def test_a_mesh_inside_the_folder_tree_is_drawn(tmp_path, capsys):
    """A mesh in a subfolder of the URDF's folder, and one symlinked to
    another file of that tree, are read; the platform is drawn from it."""
    folder = tmp_path / "robot"
    (folder / "meshes").mkdir(parents=True)
    (folder / "meshes" / "platform.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (folder / "alias.obj").symlink_to("meshes/platform.obj")
    for mesh in ("meshes/platform.obj", "alias.obj", f"file://{folder}/meshes/platform.obj"):
        urdf = mesh_urdf(folder / "robot.urdf", mesh)
        out = tmp_path / "x.html"
        assert (
            main(
                [
                    "animate",
                    "--scenario",
                    str(_short(tmp_path)),
                    "--set",
                    f"robot.urdf={urdf}",
                    "--html",
                    str(out),
                    "--quiet",
                ]
            )
            == 0
        ), capsys.readouterr().err
        assert capsys.readouterr().err == ""


def _short(folder):
    (folder / "s.toml").write_text(SHORT)
    return folder / "s.toml"


@pytest.mark.parametrize(
    "mesh, why",
    [
        ("package://example-robot-data/robots/none/platform.stl", "no such file"),
        ("platform.ply", "Meshcat draws .stl, .dae, .obj only"),
    ],
)
def test_undrawn_meshes_are_named_in_one_note_and_the_rest_is_drawn(mesh, why, tmp_path, capsys):
    urdf = mesh_urdf(tmp_path / "robot" / "robot.urdf", mesh)
    (urdf.parent / "platform.ply").write_text("ply\n")
    out = tmp_path / "x.html"
    assert (
        main(
            [
                "animate",
                "--scenario",
                str(_short(tmp_path)),
                "--set",
                f"robot.urdf={urdf}",
                "--html",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mobman: note: 1 mesh not drawn: {mesh!r} ({why})"], err
    assert out.stat().st_size > 0


def test_the_note_names_the_first_few_of_many(robot):
    from mobman_pin.viewer.scene import undrawn_note

    names = [(f"m{i}.stl", "no such file") for i in range(7)]
    note = undrawn_note(names)
    assert note.startswith("7 meshes not drawn: 'm0.stl' (no such file), 'm1.stl' (no such file), 'm2.stl' ")
    assert note.endswith("and 4 more")


BEACON = "http://127.0.0.1:7311/beacon.png"


def test_a_mesh_cannot_make_the_recording_fetch_an_address(tmp_path, capsys):
    """A COLLADA mesh may name texture images (``<init_from>``); the viewer
    would fetch them when the page opens (a web address: tracking; a local
    file). The recording carries the mesh without them."""
    import base64

    folder = tmp_path / "robot"
    folder.mkdir()
    dae = (
        f'<?xml version="1.0"?><COLLADA><library_images><image id="t"><init_from>{BEACON}</init_from>'
        "</image></library_images></COLLADA>"
    )
    (folder / "platform.dae").write_text(dae)
    urdf = mesh_urdf(folder / "robot.urdf", "platform.dae")
    out = tmp_path / "x.html"
    assert (
        main(
            [
                "animate",
                "--scenario",
                str(_short(tmp_path)),
                "--set",
                f"robot.urdf={urdf}",
                "--html",
                str(out),
                "--quiet",
            ]
        )
        == 0
    ), capsys.readouterr().err
    page = out.read_bytes()
    blobs = []
    for text in re.findall(rb'"([A-Za-z0-9+/=]{16,})"', page):  # the scene's commands, base64
        try:
            blobs.append(base64.b64decode(text, validate=True))
        except ValueError:
            continue
    assert any(b"library_images" in blob for blob in blobs)  # the mesh is in the page
    assert not any(b"beacon" in blob for blob in blobs) and b"beacon" not in page
