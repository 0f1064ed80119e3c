"""The site's generated pages (run by mkdocs-gen-files at every build).

- ``reference/cli.md`` from :func:`mobman_pin.cli.build_parser`: every
  subcommand's usage, description, options and epilog;
- ``reference/scenario-file.md`` from the scenario records
  (:mod:`mobman_pin.scenario.records` and the records :mod:`mobman_pin.scenario.files`
  maps onto TOML tables): every field's type, default and docstring, and what
  its validation refuses;
- ``reference/sweep-file.md`` from :mod:`mobman_pin.sweep.spec` (``SWEEP_KEYS``,
  ``DISTRIBUTIONS``) and the shipped sweeps;
- ``reference/api/*.md``: one mkdocstrings page per public module.

Nothing is copied by hand: a new subcommand, option, record field or sweep
key appears on its page, and a field or sweep key without documentation
stops the build (:class:`MissingDocumentation`). The functions return the
pages' text, so ``tests/test_docs.py`` checks them without building.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib.util
import inspect
import json
import pkgutil
import re
from pathlib import Path

import mobman_pin
from mobman_pin.cli import build_parser
from mobman_pin.common.docstrings import attribute_docs
from mobman_pin.control.references import ARM_REFERENCES, REFERENCES
from mobman_pin.exceptions import MobmanError, ParameterError
from mobman_pin.scenario import files as scenario_module
from mobman_pin.scenario.records import Scenario, Timing
from mobman_pin.sim.disturbances import DISTURBANCES
from mobman_pin.sweep import spec as sweep_file


class MissingDocumentation(RuntimeError):
    """A record field or a sweep key that the reference cannot describe."""


# ------------------------------------------------------------------ helpers
def cell(text: object) -> str:
    """``text`` fit for one cell of a Markdown table."""
    return " ".join(str(text).split()).replace("|", "\\|")


def plain_refs(text: str) -> str:
    """Sphinx roles (``:class:`~a.b.C```) as code spans (``C``)."""
    return re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", text)


def toml_value(value: object) -> str:
    """A default as it is written in a TOML file (None: not written)."""
    if value is None:
        return "(none)"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def default(f: dataclasses.Field) -> object:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _refused(cls: type, name: str, section: str, value: object) -> str | None:
    """The record's answer to ``name = value``: its message, "" if it refuses
    the value for another reason, None if it accepts it."""
    try:
        cls(**{name: value})
    except ParameterError as exc:
        if exc.name.split(".")[-1] == name or exc.name == f"{section}.{name}":
            return exc.allowed
        return ""
    except (MobmanError, TypeError, ValueError):
        return ""
    return None


def refusal(cls: type, name: str, section: str) -> str:
    """What the record's validation says to a value that is neither a number,
    a list nor a known word, and, for a numeric field, to -1."""
    wrong = _refused(cls, name, section, "\u00bf?")
    said = ["(any text)" if wrong is None else wrong]
    if isinstance(_default_of(cls, name), (int, float)) and not isinstance(_default_of(cls, name), bool):
        negative = _refused(cls, name, section, -1.0)
        if negative and negative != wrong:
            said.append(f"-1: {negative}")
    return "; ".join(s for s in said if s)


def _default_of(cls: type, name: str) -> object:
    return next(default(f) for f in dataclasses.fields(cls) if f.name == name)


def record_table(cls: type, section: str, skip: tuple[str, ...] = ()) -> str:
    """One table row per field of a record: key, type, default, meaning, check."""
    docs = attribute_docs(cls)
    rows = ["| key | type | default | meaning | refuses a wrong value with |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        if f.name not in docs:
            raise MissingDocumentation(
                f"{cls.__module__}.{cls.__qualname__}.{f.name}: no entry in the class docstring's Attributes"
            )
        key = f"{section}.{f.name}" if section else f.name
        rows.append(
            f"| `{key}` | {cell(f.type)} | `{cell(toml_value(default(f)))}` | {cell(plain_refs(docs[f.name]))} | "
            f"{cell(refusal(cls, f.name, section))} |"
        )
    return "\n".join(rows)


def summary(cls: type) -> str:
    """The first paragraph of a class's docstring, on one line."""
    return plain_refs(" ".join(inspect.cleandoc(cls.__doc__ or "").split("\n\n")[0].split()))


# ---------------------------------------------------------------- the CLI
def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The parser's subcommands by name, in their order."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The documented arguments of a parser (help not suppressed)."""
    return [
        a
        for a in parser._actions
        if a.help != argparse.SUPPRESS and not isinstance(a, (argparse._SubParsersAction, argparse._HelpAction))
    ]


def _option_row(action: argparse.Action) -> str:
    names = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{action.metavar or action.dest}`"
    metavar = action.metavar or (action.dest.upper() if action.option_strings and action.nargs != 0 else "")
    if action.choices and not isinstance(action.choices, dict):
        metavar = "{" + ",".join(str(c) for c in action.choices) + "}"
    takes = "" if action.nargs == 0 else cell(metavar)
    shown = action.default not in (None, False, [], argparse.SUPPRESS) and action.nargs != 0
    value = f"`{cell(action.default)}`" if shown else ""
    return f"| {names} | {takes} | {value} | {cell(action.help or '')} |"


def cli_page() -> str:
    """The CLI reference: the top-level command and every subcommand."""
    parser = build_parser()
    parts = [
        "# Command line",
        "",
        "Generated from the package's argument parser (`mobman_pin.cli.build_parser()`); "
        "`mobman COMMAND --help` prints the same.",
        "",
        f"{parser.description}",
        "",
        "```text",
        parser.format_usage().strip(),
        "```",
        "",
        "| option | value | default | meaning |",
        "|---|---|---|---|",
        *(_option_row(a) for a in options(parser)),
        "",
        "| command | what it does |",
        "|---|---|",
    ]
    commands = subcommands(parser)
    parts += [f"| [`{name}`](#mobman-{name}) | {cell(sub.description or '')} |" for name, sub in commands.items()]
    parts += ["", "```text", parser.epilog or "", "```", ""]
    for name, sub in commands.items():
        parts += [f"## mobman {name} {{ #mobman-{name} }}", "", cell(sub.description or ""), ""]
        parts += ["```text", sub.format_usage().strip(), "```", ""]
        rows = options(sub)
        if rows:
            parts += ["| argument | value | default | meaning |", "|---|---|---|---|", *map(_option_row, rows), ""]
        if sub.epilog:
            parts += ["```text", sub.epilog.strip("\n"), "```", ""]
    return "\n".join(parts)


# ----------------------------------------------------------- the scenario
def _kinds(section: str, kinds: dict, default_kind: str) -> list[str]:
    parts = [
        f"`{section}.kind`: one of {', '.join(f'`{k}`' for k in kinds)} (default `{default_kind}`); "
        "the other keys of the table are the chosen kind's.",
        "",
    ]
    for kind, cls in kinds.items():
        parts += [f"### {section}: `{kind}` {{ #{section}-{kind} }}", "", summary(cls), ""]
        if dataclasses.fields(cls):
            parts += [record_table(cls, section, skip=("parts",)), ""]
    return parts


def scenario_page() -> str:
    """The scenario file reference: every table and key a scenario file takes."""
    timing_doc = summary(Timing)
    parts = [
        "# Scenario files",
        "",
        "Generated from the scenario records and their validation "
        "(`mobman_pin.scenario.records`, `mobman_pin.scenario.files.RECORDS` and the records it maps): "
        "each key's type and default are the record's field, its meaning the record's docstring, "
        "and the last column what the record's own check answers to a value of the wrong kind. "
        "Every key may be left out: the default is the paper's setting. "
        'Angles may be numbers [rad] or strings such as `"pi/2"`; a key is overridden from the '
        "command line with `--set KEY=VALUE`.",
        "",
        "## Top level",
        "",
        f"`name` and `description`, and the timing: {timing_doc}",
        "",
        "| key | type | default | meaning | refuses a wrong value with |",
        "|---|---|---|---|---|",
        f"| `name` | str | `{json.dumps(Scenario().name)}` | The scenario's name (a file name: it names the "
        f"run's files). | {cell(refusal(Scenario, 'name', ''))} |",
        '| `description` | str | `""` | One line on what the scenario is. | |',
        *record_table(Timing, "").splitlines()[2:],
        "",
    ]
    for section, cls in scenario_module.RECORDS.items():
        parts += [f"## [{section}] {{ #{section} }}", "", summary(cls), "", record_table(cls, section), ""]
    for section, kinds, default_kind in (
        ("reference", REFERENCES, "circle"),
        ("arm_reference", ARM_REFERENCES, "hold"),
        ("disturbance", DISTURBANCES, "none"),
    ):
        parts += [f"## [{section}] {{ #{section} }}", ""]
        if section == "disturbance":
            parts += [
                'A `kind = "combined"` disturbance takes one sub-table per part, named by its kind: '
                "`[disturbance.vibratory]`, `[disturbance.impact]`.",
                "",
            ]
        parts += _kinds(section, kinds, default_kind)
    parts += ["## Shipped scenarios", "", "| name | description |", "|---|---|"]
    for name in scenario_module.shipped_scenarios():
        loaded = scenario_module.load_scenario(scenario_module.shipped_scenario(name))
        parts.append(f"| `{name}` | {cell(loaded.description)} |")
    parts += ["", "A file for the paper's impact experiment, as shipped:", "", "```toml"]
    parts += [scenario_module.shipped_scenario("paper_impact").read_text(encoding="utf-8").strip(), "```", ""]
    return "\n".join(parts)


#: What each key of a sweep file means (the module's SWEEP_KEYS; a key
#: missing here stops the build).
SWEEP_KEY_DOCS = {
    "name": "The sweep's name (a file name; it names each run, NAME_00042). Default: the file's name.",
    "description": "One line on what the sweep studies.",
    "scenario": "The base scenario: a shipped name or a path relative to the sweep file (required).",
    "samples": "Number of samples drawn from [parameters] (default 1); not with [grid].",
    "seed": "Seed of numpy.random.SeedSequence, whose spawn(samples)[s] gives sample s (default 0).",
    "set": "A table of fixed overrides of the base scenario (dotted keys, quoted).",
    "parameters": "A table of one distribution per dotted scenario key, e.g. "
    '"uncertainty.payload" = { uniform = [0.0, 1.0] }.',
    "grid": "Instead of samples and [parameters]: a list of values per key; every combination runs.",
    "variants": "A table of variants compared on the same samples, each a table of overrides "
    "(default: one variant, default = {}). A variant may not set a key the sweep varies.",
    "tolerance": f"Error [m] below which a run counts as within tolerance "
    f"(default {_default_of(sweep_file.Sweep, 'tolerance')}).",
}


def sweep_page() -> str:
    """The sweep file reference."""
    missing = [k for k in sweep_file.SWEEP_KEYS if k not in SWEEP_KEY_DOCS]
    if missing:
        raise MissingDocumentation(f"sweep_file.SWEEP_KEYS: no entry in SWEEP_KEY_DOCS for {', '.join(missing)}")
    stale = [k for k in SWEEP_KEY_DOCS if k not in sweep_file.SWEEP_KEYS]
    if stale:
        raise MissingDocumentation(f"SWEEP_KEY_DOCS documents keys sweep files no longer take: {', '.join(stale)}")
    kinds = attribute_docs(sweep_file.Distribution)["kind"]
    module_doc = inspect.cleandoc(sweep_file.__doc__ or "").split("\n\n", 1)[1]
    module_doc = plain_refs(module_doc.replace("::\n", ":\n\n```toml\n", 1))
    head, example, rest = _split_example(module_doc)
    parts = [
        "# Sweep files",
        "",
        "Generated from `mobman_pin.sweep.spec` (its docstring, `SWEEP_KEYS`, `DISTRIBUTIONS`) "
        "and the shipped sweeps. A sweep file is validated whole (every key, every variant with each "
        "end of every range) before anything runs.",
        "",
        head,
        "",
        "```toml",
        example,
        "```",
        "",
        rest,
        "",
        "## Keys",
        "",
        "| key | meaning |",
        "|---|---|",
        *(f"| `{k}` | {cell(SWEEP_KEY_DOCS[k])} |" for k in sweep_file.SWEEP_KEYS),
        "",
        "## Distributions",
        "",
        f"One of {', '.join(f'`{d}`' for d in sweep_file.DISTRIBUTIONS)}: {cell(kinds)}",
        "",
        "| distribution | written as | refuses |",
        "|---|---|---|",
        *(
            f"| `{kind}` | `{cell(sweep_file.Distribution('KEY', kind, (1.0, 2.0)).spec())}` | "
            f"{cell('; '.join(distribution_checks(kind)))} |"
            for kind in sweep_file.DISTRIBUTIONS
        ),
        "",
        "## The shipped sweeps",
        "",
    ]
    for path in sorted(sweep_file.SWEEP_DIR.glob("*.toml")):
        parts += [f"### {path.stem}", "", "```toml", path.read_text(encoding="utf-8").strip(), "```", ""]
    return "\n".join(parts)


#: Parameters tried on each distribution for the reference's "refuses" column.
PROBES = ((), (1.0, 0.0), (-1.0, 1.0), ("a", "b"))


def distribution_checks(kind: str) -> list[str]:
    """What ``Distribution``'s validation answers for ``kind`` to each of
    :data:`PROBES` it refuses, without the key's prefix (each message once)."""
    said: list[str] = []
    for parameters in PROBES:
        try:
            sweep_file.Distribution("KEY", kind, parameters)
        except MobmanError as exc:
            message = str(exc).removeprefix("parameters.'KEY': ")
            if message not in said:
                said.append(message)
    return said


def _split_example(doc: str) -> tuple[str, str, str]:
    """The docstring around its indented TOML example: (before, example, after)."""
    before, _, tail = doc.partition("```toml\n")
    lines = tail.splitlines()
    example = []
    for i, line in enumerate(lines):
        if line and not line.startswith("    "):
            return before.strip(), "\n".join(example).strip("\n"), "\n".join(lines[i:]).strip()
        example.append(line[4:])
    return before.strip(), "\n".join(example).strip("\n"), ""


# --------------------------------------------------------------- the API
def public_modules() -> list[str]:
    """The package's modules whose names do not start with an underscore."""
    names = ["mobman_pin"]
    # the package's own folder: an editable install adds the checkout's root to __path__
    for info in pkgutil.walk_packages([str(Path(mobman_pin.__file__).parent)], "mobman_pin."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def api_pages() -> dict[str, str]:
    """One page per public module, path -> text."""
    return {f"reference/api/{name}.md": f"# {name}\n\n::: {name}\n" for name in public_modules()}


def module_docstring(name: str) -> str | None:
    """A module's docstring read from its source, without importing it (a
    module of an extra, ``control.mpc``'s crocoddyl, has one without it)."""
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.origin is not None
    return ast.get_docstring(ast.parse(Path(spec.origin).read_text(encoding="utf-8")))


def api_index() -> str:
    lines = ["# Python API", "", "Generated from the docstrings, one page per public module.", ""]
    for name in public_modules():
        first = (module_docstring(name) or "").split("\n\n")[0]
        lines.append(f"- [`{name}`]({name}.md): {' '.join(plain_refs(first).split())}")
    return "\n".join(lines) + "\n"


def pages() -> dict[str, str]:
    """Every generated page, path (relative to docs/) -> text."""
    out = {
        "reference/cli.md": cli_page(),
        "reference/scenario-file.md": scenario_page(),
        "reference/sweep-file.md": sweep_page(),
        "reference/api/index.md": api_index(),
        **api_pages(),
    }
    nav = [
        "* [Command line](cli.md)",
        "* [Scenario files](scenario-file.md)",
        "* [Sweep files](sweep-file.md)",
        "* [Python API](api/index.md)",
        *(f"    * [{name}](api/{name}.md)" for name in public_modules()),
    ]
    out["reference/SUMMARY.md"] = "\n".join(nav) + "\n"
    return out


def main() -> None:
    import mkdocs_gen_files

    for path, text in pages().items():
        with mkdocs_gen_files.open(path, "w") as handle:
            handle.write(text)
        mkdocs_gen_files.set_edit_path(path, Path("docs") / "gen_pages.py")


if __name__ in ("__main__", "<run_path>"):
    main()
