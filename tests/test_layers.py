"""The house's contract: every import in the package goes from a unit (a
subpackage, or a top-level module) to a unit on a lower floor of the list in
docs/design.md (section "The house"), and the modules inside one unit import
each other without a cycle."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "mobman_pin"

#: Modules that are not Python files: the compiled core (cpp/), which imports nothing of the package.
COMPILED = {"_core"}


def floors() -> dict[str, int]:
    text = (ROOT / "docs" / "design.md").read_text()
    block = re.search(r"<!-- packages -->(.*?)<!-- /packages -->", text, re.S).group(1)
    out = {}
    for line in block.strip().splitlines():
        level, names = line.split(":", 1)
        for name in names.split(","):
            out[name.strip()] = int(level)
    return out


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def unit(module: str) -> str:
    """The unit a module belongs to: its subpackage, or itself at the top level."""
    return module.split(".")[0]


def package_of(path: Path) -> list[str]:
    parts = list(path.relative_to(PACKAGE).parent.parts)
    return parts


def imported_modules(path: Path) -> set[str]:
    """Package modules imported by the file, anywhere in it, as dotted names under mobman_pin."""
    known = {module_name(p) for p in PACKAGE.rglob("*.py")} | COMPILED
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_of(path)[: len(package_of(path)) - node.level + 1]
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.startswith("mobman_pin"):
                target = node.module.split(".")[1:]
            else:
                continue
            modules = [c for c in (".".join(target + [alias.name]) for alias in node.names) if c in known]
            found.update(modules or [".".join(target) or "__init__"])  # from . import a, b: both
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("mobman_pin"):
                    found.add(".".join(alias.name.split(".")[1:]) or "__init__")
    return found


def graph() -> dict[str, set[str]]:
    return {module_name(p): imported_modules(p) for p in PACKAGE.rglob("*.py")}


def test_every_unit_is_on_a_floor():
    order = floors()
    units = {unit(module_name(p)) for p in PACKAGE.rglob("*.py")} | COMPILED
    assert units == set(order), (units - set(order), set(order) - units)


def test_imports_only_go_down():
    order = floors()
    upward = []
    for name, targets in graph().items():
        for target in targets:
            if unit(target) != unit(name) and order[unit(target)] >= order[unit(name)]:
                upward.append(f"{name} (floor {order[unit(name)]}) imports {target} (floor {order[unit(target)]})")
    assert not upward, "\n".join(upward)


def cycles_within_units(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle of imports between modules of one unit, as a path (depth-first)."""
    found, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for target in sorted(edges.get(node, ())):
            if target == node or unit(target) != unit(node) or target not in edges:
                continue
            if state.get(target) == "open":
                found.append(path[path.index(target) :] + [target])
            elif target not in state:
                visit(target, path + [target])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    return found


def test_no_cycle_inside_a_unit():
    edges = graph()
    # a package's __init__ re-exporting its modules is no cycle: its modules never import it
    cycles = cycles_within_units(edges)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_the_extension_is_imported_by_the_bridge_alone():
    """``_core`` is loaded by name (so that a missing or stale build is reported, not raised): every mention of
    loading it, as an import or by name, is in compiled/bridge.py."""
    loads = re.compile(r"import_module\([^)]*_core|import\s.*\b_core\b", re.I)
    importers = sorted(
        module_name(p) for p in PACKAGE.rglob("*.py") if any(loads.search(line) for line in p.read_text().splitlines())
    )
    assert importers == ["compiled.bridge"], importers


def test_the_check_sees_an_upward_import():
    """The parser finds relative imports across subpackages and inside functions, and the checks catch a cycle."""
    assert {"model.urdf_io", "model.paper", "model.kinematics"} <= imported_modules(PACKAGE / "model" / "robot.py")
    assert "results.plots" in imported_modules(PACKAGE / "studies" / "reproduce_paper.py")  # inside run_paper()
    assert "model.robot" in imported_modules(PACKAGE / "viewer" / "scene.py")  # from ..model.robot
    assert cycles_within_units({"a.x": {"a.y"}, "a.y": {"a.x"}, "b": {"a.x"}}) == [["a.x", "a.y", "a.x"]]
    assert cycles_within_units({"a.x": {"b.y"}, "b.y": {"a.x"}}) == []  # across units: the floors' test


def test_no_document_of_the_package_points_outside_the_repository():
    pattern = re.compile(r"DESIGN\.md|shared/|\.\./")
    offenders = []
    for path in (
        list(PACKAGE.rglob("*.py"))
        + list(PACKAGE.rglob("*.toml"))
        + [ROOT / "urdf" / "mobile_manipulator.urdf", ROOT / "README.md", ROOT / "docs" / "design.md"]
    ):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_the_guide_draws_the_house_as_it_is():
    """docs/guide/contributing.md's diagram is ``python docs/house.py``'s output for this checkout."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("house", ROOT / "docs" / "house.py")
    house = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(house)
    page = (ROOT / "docs" / "guide" / "contributing.md").read_text()
    drawn = re.search(r"<!-- house -->\n(.*?)\n<!-- /house -->", page, re.S).group(1)
    assert drawn == house.draw(None), "run python docs/house.py and paste its output into the guide"
    # the drawing and the contract agree: every arrow goes down the floors of docs/design.md
    order = floors()
    for line in drawn.splitlines():
        if " --> " in line:
            source, target = (name.strip() for name in line.split(" --> "))
            names = {name.strip("_"): name for name in order}
            assert order[names[source]] > order[names[target]], line
