"""The dependency graph points one way: every import in the package goes to
a lower layer of the list in docs/design.md (section "Layers")."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "mobman_pin"


def layers() -> dict[str, int]:
    text = (ROOT / "docs" / "design.md").read_text()
    block = re.search(r"<!-- layers -->(.*?)<!-- /layers -->", text, re.S).group(1)
    out = {}
    for line in block.strip().splitlines():
        level, names = line.split(":", 1)
        for name in names.split(","):
            out[name.strip()] = int(level)
    return out


#: Modules that are not Python files: the compiled core (cpp/), which imports nothing of the package.
COMPILED = {"_core"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def package_of(path: Path) -> list[str]:
    parts = list(path.relative_to(PACKAGE).parent.parts)
    return parts


def imported_modules(path: Path) -> set[str]:
    """Package modules imported by the file, anywhere in it, as layer names."""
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


def test_every_module_is_in_a_layer():
    order = layers()
    modules = {module_name(p) for p in PACKAGE.rglob("*.py")} | COMPILED
    assert modules == set(order), (modules - set(order), set(order) - modules)


def test_imports_only_go_down():
    order = layers()
    upward = []
    for path in PACKAGE.rglob("*.py"):
        name = module_name(path)
        for target in imported_modules(path):
            if order[target] >= order[name]:
                upward.append(f"{name} (layer {order[name]}) imports {target} (layer {order[target]})")
    assert not upward, "\n".join(upward)


def test_the_check_sees_an_upward_import(tmp_path):
    """The parser finds a relative import inside a function (as the package writes them)."""
    path = PACKAGE / "model.py"
    assert "urdf_io" in imported_modules(path) and {"paper", "kinematics"} <= imported_modules(path)
    assert "plots" in imported_modules(PACKAGE / "reproduce_paper.py")  # imported inside run_paper()
    assert "model" in imported_modules(PACKAGE / "viewer" / "scene.py")  # from ..model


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
