"""A hostile campaign against the command line: every case is a user
mistake or an attack (a scenario value, a --set, a file the package reads, a
name that becomes a path, a port) and must end in one line naming what was
wrong, exit status 2, no traceback, and nothing written outside --out.
Signals are attacked in test_cli.py and test_viewer.py."""

import zipfile

import numpy as np
import pytest
from refusals import assert_one_error_line

from mobman_pin.cli import main

SHORT = 'name = "short"\nduration = 0.2\n'

URDF_CASES = {
    "entity": '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaa">]>\n<robot name="x">&a;</robot>',
    "malformed": '<robot name="x"><link name="a"></robot>',
    "not_a_robot": '<model name="x"/>',
    "negative_mass": '<robot name="x"><link name="a"><inertial><mass value="-1"/></inertial></link></robot>',
    "nan_mass": '<robot name="x"><link name="a"><inertial><mass value="nan"/></inertial></link></robot>',
    "binary": "\x00\x01\x02",
}


def _files(tmp_path):
    (tmp_path / "s.toml").write_text(SHORT)
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "latin1.toml").write_bytes("name = 'caf\xe9'\n".encode("latin-1"))
    (tmp_path / "folder.toml").mkdir()
    for name, text in URDF_CASES.items():
        (tmp_path / f"{name}.urdf").write_text(text)
    (tmp_path / "noise.npz").write_bytes(np.random.default_rng(0).bytes(4000))
    np.savez(tmp_path / "wrong_arrays.npz", a=np.zeros(3))
    with zipfile.ZipFile(tmp_path / "truncated.npz", "w") as archive:
        archive.writestr("t.npy", b"\x93NUMPY garbage")
    np.savez(
        tmp_path / "pickled.npz",
        **{k: np.zeros(2) for k in ("t", "q", "eta", "tau", "d", "d_hat", "y", "y_des", "ee", "ee_des")},
        info_json=np.array([{"a": 1}], dtype=object),
    )
    return tmp_path


S = "{d}/s.toml"
CASES = [
    # scenario values through --set
    ("negative duration", ["simulate", S, "--set", "duration=-1"], r"duration = -1: must be > 0"),
    ("nan duration", ["simulate", S, "--set", "duration=nan"], r"duration = nan: must be finite"),
    ("infinite duration", ["simulate", S, "--set", "duration=inf"], r"duration = inf: must be finite"),
    ("overflowing number", ["simulate", S, "--set", "duration=1e400"], r"duration = inf: must be finite"),
    ("periods that do not divide", ["simulate", S, "--set", "dt_plant=7e-4"], r"whole multiple of dt_plant"),
    (
        "observer faster than a sample",
        ["simulate", S, "--set", "observer.gains=[1e9, 1, 1, 1]"],
        r"l_i \* dt_control must be <= 1",
    ),
    ("observer gains as text", ["simulate", S, "--set", "observer.gains=abc"], r"observer.gains = 'abc'"),
    ("too many PD gains", ["simulate", S, "--set", "controller.kp=[1, 2]"], r"expected one number or 4"),
    ("boolean gain", ["simulate", S, "--set", "controller.kd=true"], r"controller.kd = True: expected a number"),
    ("short base pose", ["simulate", S, "--set", "initial.base=[0, 0]"], r"initial.base .*expected 3 numbers"),
    ("arm angle as a word", ["simulate", S, "--set", 'initial.arm=["x", 0]'], r"initial.arm\[0\] = 'x'"),
    ("unknown reference kind", ["simulate", S, "--set", "reference.kind=spiral"], r"reference.kind = 'spiral'"),
    ("zero radius", ["simulate", S, "--set", "reference.radius=0"], r"reference.radius = 0: must be > 0"),
    (
        "no impact instants",
        ["simulate", S, "--set", "disturbance.kind=impact", "--set", "disturbance.instants=[]"],
        r"disturbance.instants .*at least one",
    ),
    (
        "impact shape as a number",
        ["simulate", S, "--set", "disturbance.kind=impact", "--set", "disturbance.shape=1"],
        r"disturbance.shape = 1",
    ),
    (
        "combined part not a table",
        ["simulate", S, "--set", "disturbance.kind=combined", "--set", "disturbance.impact=3"],
        r"\[disturbance.impact\] must be a table",
    ),
    ("zero mass scale", ["simulate", S, "--set", "uncertainty.base_mass_scale=0"], r"base_mass_scale = 0"),
    ("negative wheel radius", ["simulate", S, "--set", "robot.wheel_radius=-0.05"], r"robot.wheel_radius"),
    ("empty arm", ["simulate", S, "--set", "robot.arm=[]"], r"initial.arm .*expected 0 numbers"),
    ("negative metrics window", ["simulate", S, "--set", "metrics_start=-1"], r"metrics_start = -1"),
    ("section as a value", ["simulate", S, "--set", "controller=3"], r"\[controller\] must be a table"),
    ("unknown section", ["simulate", S, "--set", "a.b.c=1"], r"unknown key 'a'"),
    ("no value", ["simulate", S, "--set", "duration"], r"expected key=value"),
    ("no key", ["simulate", S, "--set", "=3"], r"is not a key"),
    ("a table where a number goes", ["simulate", S, "--set", "duration={{a = 1}}"], r"duration = \{'a': 1\}"),
    # the physical robot's records
    ("negative encoder counts", ["simulate", S, "--set", "sensors.counts=-1"], r"sensors.counts = -1"),
    ("fractional delay", ["simulate", S, "--set", "sensors.delay=1.5"], r"sensors.delay = 1.5"),
    ("enabled as a word", ["simulate", S, "--set", "sensors.enabled=yes"], r"sensors.enabled = 'yes'"),
    ("unknown pose source", ["simulate", S, "--set", "sensors.pose=gps"], r"sensors.pose = 'gps'"),
    ("negative seed", ["simulate", S, "--set", "sensors.seed=-3"], r"sensors.seed = -3"),
    (
        "noise per joint, wrong count",
        ["simulate", S, "--set", "sensors.velocity_noise=[0.1, 0.1]"],
        r"sensors.velocity_noise .*expected one number or 4",
    ),
    ("limits as a word", ["simulate", S, "--set", "actuators.limits=abc"], r"actuators.limits = 'abc'"),
    ("zero torque limit", ["simulate", S, "--set", "actuators.limits=[1, 1, 0, 1]"], r"actuators.limits\[2\] = 0"),
    ("negative lag", ["simulate", S, "--set", "actuators.lag=-0.1"], r"actuators.lag = -0.1"),
    ("negative friction", ["simulate", S, "--set", "friction.viscous=-1"], r"friction.viscous = -1"),
    (
        "friction per joint, wrong count",
        ["simulate", S, "--set", "friction.coulomb=[1, 2, 3]"],
        r"friction.coulomb .*expected one number or 4",
    ),
    (
        "vibration above the plant's Nyquist rate",
        ["simulate", S, "--set", "disturbance.kind=vibratory", "--set", "disturbance.frequencies=[1e308, 1e308]"],
        r"disturbance.frequencies = \[1e\+308, 1e\+308\]: must be below 500 Hz",
    ),
    (
        "combined vibration above it",
        [
            "simulate",
            S,
            "--set",
            "disturbance.kind=combined",
            "--set",
            "disturbance.vibratory={{frequencies=[1e6], amplitudes=[1]}}",
        ],
        r"disturbance.vibratory.frequencies = \[1000000.0\]: must be below 500 Hz",
    ),
    (
        "a record of one sample",
        ["simulate", S, "--set", "record_every=1000000"],
        r"record_every = 1000000: keeps fewer than two samples of a run of 200 control periods",
    ),
    ("third-order observer", ["simulate", S, "--set", "observer.order=3"], r"observer.order = 3"),
    # names that become file paths
    ("name climbing out of --out", ["simulate", S, "--set", "name=../../escaped"], r"name = '../../escaped'"),
    ("name with a slash", ["simulate", S, "--set", 'name="a/b"'], r"name = 'a/b'"),
    ("empty name", ["simulate", S, "--set", 'name=""'], r"name = ''"),
    ("hidden-file name", ["simulate", S, "--set", "name=.bashrc"], r"name = '.bashrc'"),
    # robots named in a scenario
    ("unknown wheel joint", ["simulate", S, "--set", 'robot.wheels=["a", "b"]'], r"unknown joint 'a'"),
    ("unknown end effector", ["simulate", S, "--set", "robot.end_effector=nowhere"], r"unknown frame 'nowhere'"),
    ("missing URDF", ["simulate", S, "--set", "robot.urdf=/nonexistent/robot.urdf"], r"no such file"),
    (
        "a wheel used as an arm joint",
        ["simulate", S, "--set", 'robot.arm=["right_wheel_joint", "arm_joint_2"]'],
        r"named twice",
    ),
    ("singular start", ["simulate", S, "--set", "initial.arm=[0.3, 0.0]"], r"Phi_r is singular"),
    # files the package reads
    ("scenario that is a folder", ["simulate", "{d}/folder.toml"], r"folder.toml is a folder, not a regular file"),
    ("scenario not in UTF-8", ["simulate", "{d}/latin1.toml"], r"is not a TOML file"),
    ("missing scenario", ["simulate", "{d}/none.toml"], r"does not exist"),
    (
        "unknown shipped scenario",
        ["animate", "--scenario", "paper_impakt", "--html", "{d}/x.html"],
        r"did you mean 'paper_impact'",
    ),
    *[(f"URDF: {name}", ["info", "--urdf", f"{{d}}/{name}.urdf"], r"URDF .*" + name) for name in URDF_CASES],
    (
        "result of random bytes",
        ["animate", "--result", "{d}/noise.npz", "--html", "{d}/x.html"],
        r"is not a mobman_pin result file",
    ),
    (
        "result without its arrays",
        ["animate", "--result", "{d}/wrong_arrays.npz", "--html", "{d}/x.html"],
        r"is not a mobman_pin result file",
    ),
    (
        "truncated result",
        ["animate", "--result", "{d}/truncated.npz", "--html", "{d}/x.html"],
        r"is not a mobman_pin result file",
    ),
    (
        "result holding a pickle",
        ["animate", "--result", "{d}/pickled.npz", "--html", "{d}/x.html"],
        r"is not a mobman_pin result file",
    ),
    ("missing result", ["animate", "--result", "{d}/none.npz", "--html", "{d}/x.html"], r"does not exist"),
    # output paths
    ("--out under a file", ["simulate", S, "--out", "{d}/a_file/runs"], r"cannot write to"),
    ("--out in /proc", ["simulate", S, "--out", "/proc/mobman_runs"], r"cannot write to /proc"),
    (
        "--html under a file",
        ["animate", "--scenario", S, "--html", "{d}/a_file/x.html"],
        r"output folder .*a_file is a regular file, not a folder",
    ),
    ("reproduce --out under a file", ["reproduce", "--out", "{d}/a_file/r"], r"cannot write to"),
    # viewer parameters
    ("zero fps", ["animate", "--scenario", S, "--fps", "0", "--html", "{d}/x.html"], r"fps = 0"),
    ("nan speed", ["animate", "--scenario", S, "--speed", "nan", "--html", "{d}/x.html"], r"speed = nan"),
    # info
    ("info with an unknown arm joint", ["info", "--arm", "elbow"], r"unknown joint 'elbow'"),
    # a setting given and ignored (issue 29, item 8): an observer key beside a law that runs alone
    (
        "an observer key beside a law",
        ["simulate", S, "--set", "controller.law=pid", "--set", "observer.form=momentum"],
        r"observer.form: controller.law = 'pid' runs without the disturbance observer, so the observer set here",
    ),
    (
        "an observer key before a law",
        ["simulate", S, "--set", "observer.order=2", "--set", "controller.law=adrc"],
        r"observer.order: controller.law = 'adrc' runs without the disturbance observer",
    ),
    # a law's gains against its own stated condition (issue 29, item 9)
    *[
        (
            f"TDE m_bar_scale = {scale}",
            ["simulate", S, "--set", "controller.law=tde", "--set", f"controller.m_bar_scale={scale}"],
            rf"controller.m_bar_scale = {printed}: must be below 2: the rule M_bar = s mu diag M~ keeps the spectral",
        )
        for scale, printed in (("2.0", "2.0"), ("2.5", "2.5"), ("1e9", "1000000000.0"))
    ],
]


@pytest.mark.parametrize("label, argv, message", CASES, ids=[c[0] for c in CASES])
def test_hostile_input_gets_one_line_and_exit_2(label, argv, message, tmp_path, capsys, monkeypatch):
    folder = _files(tmp_path)
    monkeypatch.chdir(folder)
    args = [a.format(d=folder) for a in argv]
    if args[0] == "simulate" and "--out" not in args:
        args += ["--out", str(folder / "runs")]
    before = sorted(p.name for p in folder.parent.iterdir())
    status = main(args + ["--quiet"] if args[0] in ("simulate", "reproduce", "animate") else args)
    assert_one_error_line(status, capsys.readouterr().err, message, label)
    assert sorted(p.name for p in folder.parent.iterdir()) == before  # nothing written beside the folder
    assert not list(folder.rglob("*.tmp"))


def test_the_campaign_is_large_enough():
    assert len(CASES) >= 40
