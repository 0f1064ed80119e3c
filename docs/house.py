"""The package's structure drawn from its imports: units (subpackages and
top-level modules), the arrows between them, and the floors they stand on.

    python docs/house.py              # the checkout: statistics and a Mermaid diagram
    python docs/house.py --at REV     # the package as git revision REV holds it (e.g. before a restructuring)

docs/guide/contributing.md holds its output; tests/test_layers.py checks the
page's diagram against the checkout's imports.
"""

from __future__ import annotations

import argparse
import ast
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def sources(at: str | None) -> dict[str, str]:
    """Path (relative to mobman_pin/) -> text of every Python file of the package, in the checkout or at a revision."""
    if at is None:
        package = ROOT / "mobman_pin"
        return {str(p.relative_to(package)): p.read_text() for p in sorted(package.rglob("*.py"))}
    listed = subprocess.run(
        ["git", "ls-tree", "-r", "--name-only", at, "mobman_pin/"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    out = {}
    for name in listed:
        if name.endswith(".py"):
            out[name.removeprefix("mobman_pin/")] = subprocess.run(
                ["git", "show", f"{at}:{name}"], cwd=ROOT, capture_output=True, text=True, check=True
            ).stdout
    return out


def module_of(path: str) -> str:
    parts = path.removesuffix(".py").split("/")
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def imports(files: dict[str, str]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in the file)."""
    known = {module_of(p) for p in files} | {"_core"}
    graph = {}
    for path, text in files.items():
        package = path.split("/")[:-1]
        found = set()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    target = package[: len(package) - node.level + 1] + (node.module.split(".") if node.module else [])
                elif node.module and node.module.startswith("mobman_pin"):
                    target = node.module.split(".")[1:]
                else:
                    continue
                names = [n for n in (".".join(target + [a.name]) for a in node.names) if n in known]
                found.update(names or [".".join(target) or "__init__"])
            elif isinstance(node, ast.Import):
                found.update(
                    ".".join(a.name.split(".")[1:]) or "__init__" for a in node.names if a.name.startswith("mobman_pin")
                )
        graph[module_of(path)] = found - {module_of(path)}
    return graph


def unit(module: str) -> str:
    return module.split(".")[0]


def floors(edges: dict[str, set[str]]) -> dict[str, int]:
    """Each node's floor: 0 for a node that imports nothing, else one above the highest it imports."""
    memo: dict[str, int] = {}

    def floor(node: str, seen: tuple[str, ...] = ()) -> int:
        if node not in memo:
            below = [t for t in edges.get(node, ()) if t not in seen]
            memo[node] = 1 + max((floor(t, seen + (node,)) for t in below), default=-1)
        return memo[node]

    for node in edges:
        floor(node)
    return memo


def reduced(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    """The arrows no longer path implies (the transitive reduction of an acyclic graph): what the diagram draws."""

    def reach(node: str, seen: set[str]) -> set[str]:
        for target in edges.get(node, ()):
            if target not in seen:
                seen.add(target)
                reach(target, seen)
        return seen

    return {
        node: {t for t in targets if not any(t in reach(other, set()) for other in targets - {t})}
        for node, targets in edges.items()
    }


def draw(at: str | None) -> str:
    graph = imports(sources(at))
    units: dict[str, set[str]] = defaultdict(set)
    for module, targets in graph.items():
        units[unit(module)].update(unit(t) for t in targets if unit(t) != unit(module))
    module_floors, unit_floors = floors(graph), floors(units)
    arrows = sum(len(t) for t in graph.values())
    lines = [
        f"{len(graph)} modules in {len(units)} units; {arrows} imports between modules on "
        f"{max(module_floors.values()) + 1} floors; {sum(len(t) for t in units.values())} arrows between units "
        f"on {max(unit_floors.values()) + 1} floors.",
        "",
        f"The diagram draws the {sum(len(t) for t in reduced(units).values())} arrows that no longer path "
        "implies; a unit imports only units below it.",
        "",
        "```mermaid",
        "flowchart BT",
    ]
    for name in sorted(units, key=lambda u: (unit_floors[u], u)):
        size = sum(1 for m in graph if unit(m) == name)
        lines.append(f'  {name.strip("_") or name}["{name} ({size})"]')
    for name in sorted(units):
        for target in sorted(reduced(units)[name]):
            lines.append(f"  {name.strip('_')} --> {target.strip('_')}")
    lines.append("```")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--at", help="a git revision (default: the checkout)")
    args = parser.parse_args(argv)
    try:
        print(draw(args.at))
    except subprocess.CalledProcessError as exc:
        print(f"house: git could not read revision {args.at!r}: {exc.stderr.strip()}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
