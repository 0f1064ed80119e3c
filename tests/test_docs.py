"""The documentation site builds in strict mode, and its generated pages
cover the code: every subcommand and option of the CLI, every key of every
scenario record, every sweep key, every committed figure.

The build needs the docs tools (the test extra brings them); without them
the build's tests skip, or fail with MOBMAN_PIN_REQUIRE_DOCS=1 (.ci/run)."""

from __future__ import annotations

import dataclasses
import html
import importlib.util
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mobman_pin.cli import build_parser
from mobman_pin.control.references import ARM_REFERENCES, REFERENCES
from mobman_pin.scenario import files as scenario_module
from mobman_pin.scenario.records import Timing
from mobman_pin.sim.disturbances import DISTURBANCES
from mobman_pin.sweep import spec as sweep_file

#: With -n, every test here runs in one worker: the site is built once, by one worker.
pytestmark = pytest.mark.xdist_group("docs_site")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: Seconds the strict build may take on this machine (two busy cores).
BUILD_BUDGET = 60.0


def _generator():
    spec = importlib.util.spec_from_file_location("gen_pages", DOCS / "gen_pages.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


gen = _generator()


def _docs_tools() -> bool:
    names = ("mkdocs", "material", "mkdocstrings_handlers.python", "mkdocs_gen_files", "mkdocs_literate_nav")
    try:
        return all(importlib.util.find_spec(name) is not None for name in names)
    except ModuleNotFoundError:
        return False


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built in strict mode into a temporary folder: (folder, seconds)."""
    if not _docs_tools():
        if os.environ.get("MOBMAN_PIN_REQUIRE_DOCS") == "1":
            pytest.fail("MOBMAN_PIN_REQUIRE_DOCS=1 but the docs tools are not installed (pip install -e '.[docs]')")
        pytest.skip("the docs tools are not installed (pip install -e '.[docs]')")
    out = tmp_path_factory.mktemp("site") / "site"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        "NO_MKDOCS_2_WARNING": "1",
        "DISABLE_MKDOCS_2_WARNING": "true",
    }
    start = time.perf_counter()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--config-file",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(out),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    seconds = time.perf_counter() - start
    assert done.returncode == 0, done.stderr[-4000:]
    warnings = [line for line in done.stderr.splitlines() if line.startswith("WARNING")]
    assert not warnings, warnings
    return out, seconds


def _text(site_dir: Path, page: str) -> str:
    """A built page's text, tags removed and entities decoded."""
    raw = (site_dir / page / "index.html").read_text(encoding="utf-8")
    return html.unescape(re.sub(r"<[^>]+>", "", raw))


def _records():
    """(section, record class) of every table a scenario file takes."""
    yield from scenario_module.RECORDS.items()
    for section, kinds in (("reference", REFERENCES), ("arm_reference", ARM_REFERENCES), ("disturbance", DISTURBANCES)):
        for cls in kinds.values():
            yield section, cls


# ------------------------------------------------------------ the build
@pytest.mark.slow
def test_site_builds_strict_within_budget(site):
    out, seconds = site
    for page in ("index.html", "getting-started/index.html", "design/index.html", "reproduction/index.html"):
        assert (out / page).is_file(), page
    assert seconds < BUILD_BUDGET, f"the strict build took {seconds:.1f} s"


@pytest.mark.slow
def test_cli_page_lists_every_subcommand_and_option(site):
    text = _text(site[0], "reference/cli")
    parser = build_parser()
    for option in gen.options(parser):
        for flag in option.option_strings:
            assert flag in text, flag
    commands = gen.subcommands(parser)
    assert commands
    for name, sub in commands.items():
        assert f"mobman {name}" in text, name
        assert sub.format_usage().split()[2] in text  # "usage: mobman NAME ..."
        for option in gen.options(sub):
            for flag in option.option_strings or [option.dest]:
                assert flag in text, f"{name} {flag}"
            if option.help:
                assert " ".join(option.help.split()) in text, f"{name}: help of {option.dest}"
        if sub.epilog:
            assert sub.epilog.strip().splitlines()[-1].strip() in text, f"{name}: epilog"


@pytest.mark.slow
def test_scenario_page_lists_every_field_of_every_record(site):
    text = _text(site[0], "reference/scenario-file")
    for f in dataclasses.fields(Timing):
        assert f.name in text
    for section, cls in _records():
        for f in dataclasses.fields(cls):
            if f.name != "parts":  # a combined disturbance's parts are its sub-tables
                assert f"{section}.{f.name}" in text, f"{section}.{f.name}"
    for name in scenario_module.shipped_scenarios():
        assert name in text


@pytest.mark.slow
def test_sweep_page_lists_every_key_and_distribution(site):
    text = _text(site[0], "reference/sweep-file")
    for key in sweep_file.SWEEP_KEYS:
        assert key in text
    for kind in sweep_file.DISTRIBUTIONS:
        assert f"{{ {kind} = [1.0, 2.0] }}" in text
        checks = gen.distribution_checks(kind)
        assert checks and all(check in text for check in checks), kind
    assert "needs low > 0" in text  # loguniform's own rule, from its validation


@pytest.mark.slow
def test_api_pages_hold_each_public_module(site):
    for name in gen.public_modules():
        page = site[0] / "reference" / "api" / name / "index.html"
        assert page.is_file(), name
    text = _text(site[0], "reference/api/mobman_pin.control.controller")
    assert "DecouplingController" in text and "ControllerSettings" in text
    roles = re.compile(r":(class|func|meth|mod|data|attr|exc):`")
    for page in (site[0] / "reference" / "api").glob("*/index.html"):
        assert not roles.search(page.read_text(encoding="utf-8")), f"a Sphinx role left as text on {page.parent.name}"
    # a role became a link to the object's own page
    links = (site[0] / "reference" / "api" / "mobman_pin.scenario.records" / "index.html").read_text(encoding="utf-8")
    assert 'href="../mobman_pin.control.controller/#mobman_pin.control.controller.ControllerSettings"' in links


@pytest.mark.slow
def test_every_committed_figure_is_on_a_page(site):
    shown = (site[0] / "reproduction" / "index.html").read_text(encoding="utf-8") + (
        site[0] / "sweep" / "index.html"
    ).read_text(encoding="utf-8")
    for figure in sorted((DOCS / "reproduction").glob("*.png")) + sorted((DOCS / "sweep").glob("*.png")):
        assert f'{figure.name}"' in shown, figure.name
        assert (site[0] / figure.parent.name / figure.name).is_file(), figure.name
    # the tables are the committed results files' own
    first_row = next(
        line for line in (DOCS / "reproduction" / "results.md").read_text().splitlines() if "| PD |" in line
    )
    assert first_row.split("|")[3].strip() in _text(site[0], "reproduction")


# ----------------------------------------------- the generator, no build
def test_sphinx_roles_become_links_or_code():
    pytest.importorskip("griffe")
    spec = importlib.util.spec_from_file_location("griffe_roles", DOCS / "griffe_roles.py")
    assert spec is not None and spec.loader is not None
    roles = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(roles)
    here = "mobman_pin.scenario.records"
    assert (
        roles.convert(":class:`~mobman_pin.control.controller.ControllerSettings`", here)
        == "[`ControllerSettings`][mobman_pin.control.controller.ControllerSettings]"
    )
    # a relative name is looked up from the docstring's module outwards, and linked where it is defined
    assert (
        roles.convert(":class:`Scenario`", "mobman_pin.scenario.files")
        == "[`Scenario`][mobman_pin.scenario.records.Scenario]"
    )
    assert roles.convert(":data:`~mobman_pin.mujoco.model.TIMESTEP`", here) == "`TIMESTEP`"
    assert roles.convert(":func:`no_such_function`", here) == "`no_such_function`"
    assert roles.convert(":mod:`mobman_pin.model.paper`", here) == "[`mobman_pin.model.paper`][mobman_pin.model.paper]"


def test_a_field_without_documentation_stops_the_build():
    @dataclasses.dataclass(frozen=True)
    class Record:
        """A record.

        Attributes:
            documented: Has its line [m].
        """

        documented: float = 1.0
        undocumented: float = 2.0

    with pytest.raises(gen.MissingDocumentation, match="undocumented"):
        gen.record_table(Record, "record")


def test_a_sweep_key_without_documentation_stops_the_build(monkeypatch):
    monkeypatch.setattr(sweep_file, "SWEEP_KEYS", (*sweep_file.SWEEP_KEYS, "new_key"))
    with pytest.raises(gen.MissingDocumentation, match="new_key"):
        gen.sweep_page()


def test_an_option_added_to_the_parser_appears_on_the_page(monkeypatch):
    def parser_with_option():
        parser = build_parser()
        sub = gen.subcommands(parser)["simulate"]
        sub.add_argument("--brand-new", type=float, default=2.5, help="a new option [s]")
        return parser

    monkeypatch.setattr(gen, "build_parser", parser_with_option)
    page = gen.cli_page()
    assert "`--brand-new`" in page and "a new option [s]" in page and "`2.5`" in page


def test_getting_started_snippet_runs(tmp_path):
    """The Python block of the Getting started page runs as a script."""
    page = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", page, flags=re.S)
    assert blocks
    script = tmp_path / "snippet.py"
    script.write_text("\n".join(blocks), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "max |e_x|" in done.stdout
