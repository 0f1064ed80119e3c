"""Whole hostile files, fuzzed with Hypothesis: scenario and sweep TOML, URDFs
mutated from the shipped one (numbers, names, meshes, structure), result
``.npz`` files and sweep folders (Parquet parts, ``sweep.json``).

Every case is a ``mobman`` command line run in one child process
(tests/fuzz_worker.py) and must end in a valid result (exit 0) or in exactly
one ``mobman: error:`` line with exit status 2; in both: no traceback,
nothing written outside the case's own folder, no byte of a file outside the
allowed roots in any output (a planted secret, reached through symlinks,
``..`` and ``file://`` meshes), and the child's peak resident memory stays
below :data:`MAX_RSS` over the whole campaign (the child runs with a memory
budget of :data:`BUDGET`, so every request the budget refuses is refused
well below the bound).
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import select
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from refusals import assert_one_error_line

#: With -n, every test here runs in one worker: the campaign's child and its case count are one worker's.
pytestmark = pytest.mark.xdist_group("fuzz_campaign")

ROOT = Path(__file__).resolve().parents[1]

#: The memory budget the child runs with (MOBMAN_PIN_MEMORY_BUDGET).
BUDGET = "1G"

#: The child's peak resident memory over the whole campaign must stay below this [bytes].
MAX_RSS = int(1.5 * 2**30)

#: A command that takes longer than this [s] fails the campaign.
CASE_TIMEOUT = 120.0

#: What the planted secret files hold; it must never reach an output.
SECRET = b"MOBMAN-FUZZ-SECRET-0451"

#: Fixed example budget per kind of file; derandomized so CI sees the same cases.
EXAMPLES = int(os.environ.get("MOBMAN_FUZZ_EXAMPLES", "30"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)


# ------------------------------------------------------------- the child
class Worker:
    """The child process that runs the cases (stopped by its pid at the end)."""

    def __init__(self, cwd: Path):
        path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
        env = {**os.environ, "PYTHONPATH": path, "MOBMAN_PIN_MEMORY_BUDGET": BUDGET}
        self.process = subprocess.Popen(
            [sys.executable, str(ROOT / "tests" / "fuzz_worker.py")],
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.cases = 0

    def _answer(self) -> dict:
        ready, _, _ = select.select([self.process.stdout], [], [], CASE_TIMEOUT)
        if not ready:
            self.stop()
            pytest.fail(f"a case took longer than {CASE_TIMEOUT:g} s")
        line = self.process.stdout.readline()
        if not line:
            pytest.fail(f"the fuzz worker died (exit status {self.process.wait(5)})")
        return json.loads(line)

    def run(self, argv: list[str]) -> dict:
        self.process.stdin.write(json.dumps([str(a) for a in argv]) + "\n")
        self.process.stdin.flush()
        self.cases += 1
        return self._answer()

    def finish(self) -> int:
        """Close the child's input; its peak resident memory [bytes]."""
        self.process.stdin.close()
        answer = self._answer()
        self.process.wait(30)
        return answer["max_rss_bytes"]

    def stop(self) -> None:
        if self.process.poll() is None:
            os.kill(self.process.pid, 9)
            self.process.wait(10)


@pytest.fixture(scope="module")
def arena(tmp_path_factory):
    """The campaign's folder (the child's working directory), the secret
    outside it, and the child."""
    root = tmp_path_factory.mktemp("fuzz")
    secret = tmp_path_factory.mktemp("secret")
    for suffix in (".obj", ".stl", ".dae", ".urdf", ".toml", ".npz"):
        (secret / f"secret{suffix}").write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# " + SECRET + b"\n")
    worker = Worker(root)
    state = {"root": root, "secret": secret, "worker": worker, "n": 0}
    yield state
    worker.stop()


def new_case(arena) -> Path:
    arena["n"] += 1
    case = arena["root"] / f"case{arena['n']:04d}"
    case.mkdir()
    return case


def _outside(arena, case: Path) -> list[str]:
    """Everything in the campaign folder and the secret's folder except the case's own folder."""
    listing = []
    for base in (arena["root"], arena["secret"]):
        for path in sorted(base.rglob("*")):
            if case not in path.parents and path != case:
                listing.append(f"{path}:{path.stat().st_size if path.is_file() else 'dir'}")
    return listing


def _leaks_secret(path: Path) -> bool:
    data = path.read_bytes()
    if SECRET in data:
        return True
    if path.suffix == ".html":  # Meshcat commands are embedded as base64 strings
        for blob in re.findall(rb'"([A-Za-z0-9+/=]{16,})"', data):
            try:
                if SECRET in base64.b64decode(blob, validate=True):
                    return True
            except ValueError:
                continue
    return False


def check(arena, case: Path, argv: list) -> dict:
    """Run one case and check what every case must satisfy."""
    before = _outside(arena, case)
    answer = arena["worker"].run(argv)
    status, err = answer["status"], answer["stderr"]
    where = f"{argv}\nstatus {status}\nstderr: {err}"
    if status == 2:
        assert_one_error_line(status, err, label=where)
    else:
        assert status == 0 and "mobman: error" not in err and "Traceback" not in err, where
    assert _outside(arena, case) == before, f"written outside the case's folder: {where}"
    for path in case.rglob("*"):
        if path.is_file() and not path.is_symlink():  # the case's own planted links are not outputs
            assert not _leaks_secret(path), f"{path} holds the secret: {where}"
    assert not list(case.rglob("*.tmp")), where
    return answer


# ------------------------------------------------------- TOML writing
def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + " }"
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


def toml_text(pairs: dict[str, object]) -> str:
    """Dotted keys (each part quoted) = values, one a line."""
    return "".join(
        ".".join(json.dumps(p) for p in key.split(".")) + f" = {toml_value(value)}\n" for key, value in pairs.items()
    )


# ------------------------------------------------------- strategies
HOSTILE_TEXTS = [
    "../../escaped",
    "/etc/passwd",
    "file:///etc/passwd",
    "<script>alert(1)</script>",
    "x</title><script>document.title='PWNED'</script>",
    "pi/2",
    "-pi/4",
    "",
    " ",
    "a" * 300,
    "tiago",
    "momentum",
    "literal",
    "off",
    "impact",
    "combined",
    "circle",
    "figure_eight",
    "\u202e",
    "nan",
    "1e400",
    "..",
    ".hidden",
    "NUL\u0000",
]
HOSTILE_NUMBERS = [
    0,
    -1,
    1,
    2,
    3,
    7,
    1e-12,
    1e-9,
    1e-3,
    0.5,
    1e300,
    -1e300,
    float("nan"),
    float("inf"),
    float("-inf"),
    2**63,
    -(2**63),
    10**30,
    5e-324,
]
TIMING_POOL = [0, -1, 1e-12, 1e-9, 1e-7, 1e-3, 2e-3, 0.01, 0.5, 3, float("nan"), float("inf"), 1e300, "x", True]

numbers = st.one_of(st.sampled_from(HOSTILE_NUMBERS), st.floats(-1e6, 1e6), st.integers(-10, 10))
values = st.one_of(
    numbers,
    st.booleans(),
    st.sampled_from(HOSTILE_TEXTS),
    st.text(max_size=12),
    st.lists(numbers, max_size=9),
    st.lists(st.sampled_from(HOSTILE_TEXTS), max_size=3),
    st.dictionaries(st.sampled_from(["kind", "amplitude", "a", "uniform"]), numbers, max_size=2),
)


def _scenario_keys() -> list[str]:
    from mobman_pin.scenario.files import scenario_table
    from mobman_pin.scenario.records import Scenario

    keys = []

    def walk(prefix, table):
        for key, value in table.items():
            dotted = f"{prefix}{key}"
            keys.append(dotted)
            if isinstance(value, dict):
                walk(dotted + ".", value)

    walk("", scenario_table(Scenario()))
    return sorted(
        set(keys)
        | {
            "reference.kind",
            "disturbance.kind",
            "arm_reference.kind",
            "disturbance.impact",
            "disturbance.impact.amplitude",
            "record_every",
            "robot.locked.x",
            "unknown",
            "a.b.c",
        }
    )


SCENARIO_KEYS = _scenario_keys()
TIMING_KEYS = ("duration", "dt_control", "dt_plant", "record_every", "metrics_start")


@st.composite
def scenario_tables(draw):
    changes = {}
    for key in draw(st.lists(st.sampled_from(SCENARIO_KEYS), min_size=1, max_size=4, unique=True)):
        changes[key] = draw(st.sampled_from(TIMING_POOL) if key in TIMING_KEYS else values)
    return changes


# ------------------------------------------------------- scenario files
@given(changes=scenario_tables())
@FUZZ
def test_scenario_files(arena, changes):
    case = new_case(arena)
    path = case / "fuzzed.toml"
    path.write_text('name = "fuzzed"\n' + toml_text(changes), encoding="utf-8")
    check(arena, case, ["simulate", path, "--out", case / "out", "--quiet", "--set", "duration=0.02"])


@given(
    edits=st.lists(
        st.tuples(st.integers(0, 10**6), st.sampled_from(list("=\"[]{}.\n#\\'0x-,") + ["\x00", "é"])),
        min_size=1,
        max_size=6,
    )
)
@FUZZ
def test_scenario_text_mutations(arena, edits):
    case = new_case(arena)
    text = (ROOT / "mobman_pin" / "scenarios" / "physical_impact.toml").read_text()
    for position, char in edits:
        i = position % (len(text) + 1)
        text = text[:i] + char + text[i:]
    path = case / "mutated.toml"
    path.write_text(text, encoding="utf-8")
    check(arena, case, ["simulate", path, "--out", case / "out", "--quiet", "--set", "duration=0.02"])


# ------------------------------------------------------- sweep files
SWEEP_KEYS = [
    "uncertainty.payload",
    "uncertainty.base_mass_scale",
    "controller.kp",
    "observer.form",
    "disturbance.amplitude",
    "observer.gains",
    "initial.base",
    "name",
    "robot.urdf",
    "sensors.seed",
]


@st.composite
def sweep_texts(draw):
    lines = [
        f"name = {toml_value(draw(st.sampled_from(['fz', 'fz', '../fz', '<b>fz</b>', 'a' * 120])))}",
        'scenario = "paper_impact"',
        f"samples = {draw(st.sampled_from([1, 2, 0, -1, 2.5, True]))}",
        f"seed = {toml_value(draw(st.sampled_from([0, 1, -1, 2**70])))}",
        "[set]",
        "duration = 0.02",
    ]
    lines.append("[parameters]" if draw(st.booleans()) else "[grid]")
    for key in draw(st.lists(st.sampled_from(SWEEP_KEYS), max_size=2, unique=True)):
        spec = draw(
            st.one_of(
                st.builds(
                    lambda k, p: {k: p},
                    st.sampled_from(["uniform", "normal", "loguniform", "choice", "beta"]),
                    st.lists(numbers, max_size=3),
                ),
                st.lists(values, max_size=3),
                values,
            )
        )
        quoted = draw(st.booleans())
        lines.append(f"{json.dumps(key) if quoted else key} = {toml_value(spec)}")
    lines.append("[variants]")
    for variant in draw(
        st.lists(
            st.sampled_from(["PD", "PD-DOB", "../../up", "<i>x</i>", ".v", "ok"]), min_size=0, max_size=2, unique=True
        )
    ):
        table = draw(
            st.dictionaries(
                st.sampled_from(["observer.form", "controller.kp", "uncertainty.payload"]), values, max_size=1
            )
        )
        lines.append(f"{json.dumps(variant)} = {toml_value(table)}")
    return "\n".join(lines) + "\n"


@given(text=sweep_texts())
@FUZZ
def test_sweep_files(arena, text):
    case = new_case(arena)
    path = case / "fuzzed_sweep.toml"
    path.write_text(text, encoding="utf-8")
    check(
        arena,
        case,
        ["sweep", path, "--out", case / "sweep", "--workers", "0", "--no-worst", "--quiet", "--set", "duration=0.02"],
    )


# ------------------------------------------------------- URDF files
def _shipped_urdf() -> ElementTree.Element:
    return ElementTree.fromstring((ROOT / "urdf" / "mobile_manipulator.urdf").read_text())


NUMERIC_ATTRIBUTES = [
    ("mass", "value"),
    ("inertia", "ixx"),
    ("inertia", "iyy"),
    ("inertia", "izz"),
    ("inertia", "ixy"),
    ("origin", "xyz"),
    ("origin", "rpy"),
    ("axis", "xyz"),
    ("limit", "effort"),
    ("limit", "lower"),
    ("limit", "upper"),
    ("cylinder", "radius"),
    ("cylinder", "length"),
]
NUMBER_TEXTS = ["nan", "inf", "-inf", "-1", "0", "1e308", "abc", "", "0 0 0", "1 2", "1e-300", "-0.0"]
MESHES = [
    "meshes/evil.obj",
    "../secret/secret.obj",
    "{secret}/secret.obj",
    "file://{secret}/secret.stl",
    "package://../../{secret_name}/secret.obj",
    "package://example-robot-data/../../../../etc/passwd.obj",
    "missing.obj",
    "meshes/evil.dae",
    "meshes/evil.stl",
]


@st.composite
def urdf_mutations(draw):
    return draw(
        st.lists(
            st.one_of(
                st.tuples(
                    st.just("number"),
                    st.sampled_from(NUMERIC_ATTRIBUTES),
                    st.integers(0, 50),
                    st.sampled_from(NUMBER_TEXTS),
                ),
                st.tuples(
                    st.just("name"),
                    st.sampled_from(["robot", "link", "joint"]),
                    st.integers(0, 50),
                    st.sampled_from(HOSTILE_TEXTS[:6] + ["base_link", "right_wheel", "arm_link_1"]),
                ),
                st.tuples(st.just("mesh"), st.integers(0, 50), st.sampled_from(MESHES)),
                st.tuples(
                    st.just("structure"),
                    st.sampled_from(
                        [
                            "cycle",
                            "two_parents",
                            "drop_link",
                            "drop_joint",
                            "unknown_parent",
                            "duplicate_link",
                            "zero_axis",
                        ]
                    ),
                    st.integers(0, 50),
                ),
            ),
            min_size=1,
            max_size=3,
        )
    )


def apply_urdf_mutation(root: ElementTree.Element, mutation, secret: Path) -> None:
    kind = mutation[0]
    links, joints = root.findall("link"), root.findall("joint")
    if kind == "number":
        (tag, attribute), index, text = mutation[1:]
        found = [e for e in root.iter(tag) if attribute in e.attrib]
        if found:
            found[index % len(found)].set(attribute, text)
    elif kind == "name":
        tag, index, text = mutation[1:]
        found = [root] if tag == "robot" else root.findall(tag)
        found[index % len(found)].set("name", text)
    elif kind == "mesh":
        index, filename = mutation[1:]
        link = links[index % len(links)]
        visual = ElementTree.SubElement(link, "visual")
        geometry = ElementTree.SubElement(visual, "geometry")
        ElementTree.SubElement(geometry, "mesh", filename=filename.format(secret=secret, secret_name=secret.name))
    else:
        what, index = mutation[1:]
        joint = joints[index % len(joints)]
        if what == "cycle":
            joint.find("child").set("link", root.findall("link")[0].get("name"))
        elif what == "two_parents":
            extra = ElementTree.SubElement(root, "joint", name="extra_joint", type="fixed")
            ElementTree.SubElement(extra, "parent", link=links[0].get("name"))
            ElementTree.SubElement(extra, "child", link=joint.find("child").get("link"))
        elif what == "drop_link":
            root.remove(links[index % len(links)])
        elif what == "drop_joint":
            root.remove(joint)
        elif what == "unknown_parent":
            joint.find("parent").set("link", "nowhere")
        elif what == "duplicate_link":
            root.append(links[index % len(links)])
        elif what == "zero_axis":
            axis = joint.find("axis")
            if axis is not None:
                axis.set("xyz", "0 0 0")


def write_urdf_case(case: Path, arena, mutations) -> Path:
    (case / "meshes").mkdir()
    for suffix in (".obj", ".stl", ".dae"):
        (case / "meshes" / f"evil{suffix}").symlink_to(arena["secret"] / f"secret{suffix}")
    root = _shipped_urdf()
    for mutation in mutations:
        apply_urdf_mutation(root, mutation, arena["secret"])
    path = case / "robot.urdf"
    path.write_text(ElementTree.tostring(root, encoding="unicode"), encoding="utf-8")
    return path


@given(mutations=urdf_mutations(), animate=st.booleans())
@FUZZ
def test_urdf_files(arena, mutations, animate):
    case = new_case(arena)
    urdf = write_urdf_case(case, arena, mutations)
    if not animate:
        check(arena, case, ["info", "--urdf", urdf])
        return
    scenario = case / "robot.toml"
    scenario.write_text('name = "fuzzed_robot"\nduration = 0.02\n[robot]\nurdf = "robot.urdf"\n')
    check(arena, case, ["animate", "--scenario", scenario, "--html", case / "out" / "x.html", "--quiet"])


# ------------------------------------------------------- result files
@pytest.fixture(scope="module")
def clean_result(arena):
    """A real saved result of a short run, and its arrays."""
    case = new_case(arena)
    path = case / "s.toml"
    path.write_text('name = "clean"\nduration = 0.05\n')
    answer = check(arena, case, ["simulate", path, "--out", case, "--quiet"])
    assert answer["status"] == 0, answer
    with np.load(case / "clean.npz", allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


RESULT_MUTATIONS = [
    "nan",
    "reverse_t",
    "repeat_t",
    "scale_cos",
    "drop",
    "shape",
    "empty",
    "one_sample",
    "object",
    "ints",
    "huge_t",
    "info_garbage",
    "info_scenario",
    "info_urdf",
    "info_deep",
]


def mutate_result(arrays: dict, mutation: str, name: str, case: Path, arena) -> dict:
    arrays = dict(arrays)
    info = json.loads(str(arrays["info_json"]))
    n = len(arrays["t"])
    if mutation == "nan":
        arrays[name] = np.full_like(arrays[name], np.nan)
    elif mutation == "reverse_t":
        arrays["t"] = arrays["t"][::-1].copy()
    elif mutation == "repeat_t":
        arrays["t"] = np.zeros(n)
    elif mutation == "scale_cos":
        arrays["q"] = arrays["q"].copy()
        arrays["q"][:, 2:4] *= 2.0
    elif mutation == "drop":
        arrays.pop(name)
    elif mutation == "shape":
        arrays[name] = arrays[name][: n // 2]
    elif mutation == "empty":
        arrays = {k: (v[:0] if v.ndim else v) for k, v in arrays.items()}
    elif mutation == "one_sample":
        arrays = {k: (v[:1] if v.ndim else v) for k, v in arrays.items()}
    elif mutation == "object":
        arrays[name] = np.array([{"a": 1}] * n, dtype=object)
    elif mutation == "ints":
        arrays[name] = arrays[name].astype(np.int64)
    elif mutation == "huge_t":
        arrays = {k: (v[:2] if v.ndim else v) for k, v in arrays.items()}
        arrays["t"] = np.array([0.0, 3600.0 * 24])
    elif mutation == "info_garbage":
        arrays["info_json"] = np.array("{not json")
    elif mutation.startswith("info_"):
        table = info["metadata"]["scenario"]
        if mutation == "info_scenario":
            table["name"] = "x</title><script>document.title='PWNED'</script>"
        elif mutation == "info_urdf":
            urdf = write_urdf_case(case, arena, [("mesh", 1, "meshes/evil.obj"), ("mesh", 2, "{secret}/secret.obj")])
            table["robot"]["urdf"] = str(urdf)
        text = json.dumps(info)
        if mutation == "info_deep":  # JSON nested 50,000 deep (json.dumps cannot write it)
            text = text.replace(
                '"controller": {', '"controller": ' + '{"a": ' * 50_000 + "{}" + "}" * 50_000 + ', "controller_": {', 1
            )
        arrays["info_json"] = np.array(text)
    return arrays


@given(
    mutation=st.sampled_from(RESULT_MUTATIONS),
    name=st.sampled_from(["t", "q", "eta", "tau", "d", "ee", "ee_des", "y", "tau_commanded"]),
)
@FUZZ
def test_result_files(arena, clean_result, mutation, name):
    case = new_case(arena)
    arrays = mutate_result(clean_result, mutation, name, case, arena)
    path = case / "mutated.npz"
    np.savez_compressed(path, allow_pickle=True, **arrays) if mutation == "object" else np.savez_compressed(
        path, **arrays
    )
    check(arena, case, ["animate", "--result", path, "--html", case / "out" / "x.html"])


# ------------------------------------------------------- sweep folders
@pytest.fixture(scope="module")
def clean_sweep(arena):
    """A real sweep folder of four short runs (two samples, two variants)."""
    case = new_case(arena)
    path = case / "tiny.toml"
    path.write_text(
        'name = "tiny"\nscenario = "paper_impact"\nsamples = 2\nseed = 3\n[set]\nduration = 0.05\n'
        '[parameters]\n"uncertainty.payload" = { uniform = [0.0, 0.5] }\n'
        '[variants]\nPD = { "observer.form" = "off" }\nPD-DOB = {}\n'
    )
    answer = check(arena, case, ["sweep", path, "--out", case / "sweep", "--workers", "0", "--no-worst", "--quiet"])
    assert answer["status"] == 0, answer
    return case / "sweep"


FOLDER_MUTATIONS = [
    "variant",
    "drop_column",
    "wrong_type",
    "extra_column",
    "json_garbage",
    "json_partial",
    "json_variant",
    "json_runs",
    "json_base",
    "json_empty",
    "no_rows",
    "part_garbage",
]


@given(
    mutation=st.sampled_from(FOLDER_MUTATIONS),
    text=st.sampled_from(["../../../escaped", "<img src=x onerror=alert(1)>", ".hidden", "ok", "", "a/b"]),
    worst=st.booleans(),
)
@FUZZ
def test_sweep_folders(arena, clean_sweep, mutation, text, worst):
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    case = new_case(arena)
    folder = case / "sweep"
    shutil.copytree(clean_sweep, folder)
    for stale in ("report.md", "report.json", "cdf.png", "parameters.png", ".lock"):
        (folder / stale).unlink(missing_ok=True)
    parts = sorted((folder / "rows").glob("part-*.parquet"))
    info_path = folder / "sweep.json"
    info = json.loads(info_path.read_text())
    if mutation in ("variant", "drop_column", "wrong_type", "extra_column"):
        table = pq.read_table(parts[0]).to_pylist()
        for row in table:
            if mutation == "variant":
                row["variant"] = text
            elif mutation == "drop_column":
                row.pop("max_abs_e")
            elif mutation == "wrong_type":
                row["run"] = text
            else:
                row[text or "extra"] = text
        pq.write_table(pa.Table.from_pylist(table), parts[0])
    elif mutation == "json_garbage":
        info_path.write_text("{garbage")
    elif mutation == "json_partial":
        info_path.write_text(info_path.read_text()[: len(info_path.read_text()) // 2])
    elif mutation == "json_variant":
        info["variants"] = {text: {}, **info["variants"]}
        info_path.write_text(json.dumps(info))
    elif mutation == "json_runs":
        info["runs"] = text
        info_path.write_text(json.dumps(info))
    elif mutation == "json_base":
        info["base"]["name"] = text
        info["base"]["robot"]["urdf"] = str(arena["secret"] / "secret.urdf")
        info_path.write_text(json.dumps(info))
    elif mutation == "json_empty":
        info_path.write_text("{}")
    elif mutation == "no_rows":
        for part in parts:
            part.unlink()
    else:
        parts[0].write_bytes(b"PAR1" + text.encode() * 50)
    check(arena, case, ["sweep-report", folder] + ([] if worst else ["--no-worst"]))


# ------------------------------------------------------- the bound
def test_zz_the_campaign_stays_within_its_memory_bound(arena):
    """Last in the file: the child's peak resident memory over every case above."""
    cases = arena["worker"].cases
    rss = arena["worker"].finish()
    print(f"\nfuzz campaign: {cases} cases, the child's peak resident memory {rss / 2**20:.0f} MiB")
    assert cases >= 6 * EXAMPLES, f"only {cases} cases ran (run the whole file)"
    assert rss < MAX_RSS, f"the campaign's child peaked at {rss / 2**30:.2f} GiB over {cases} cases"
