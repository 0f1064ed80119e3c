"""A griffe extension for the API pages: the package's docstrings use Sphinx
roles (``:class:`~mobman_pin.control.controller.ControllerSettings```, ``:func:`simulate```,
``:mod:`.scene```); mkdocstrings reads Markdown. Each role becomes a link to
the documented object when its target imports and has a docstring of its own
(so the page holds its anchor), else a code span of its name."""

from __future__ import annotations

import importlib
import re
from typing import Any

import griffe

ROLE = re.compile(r":(class|func|meth|mod|data|attr|exc|obj):`(~?)([^`]+)`")
LINKED = ("class", "func", "meth", "mod", "exc")


def _find(path: str) -> object | None:
    """The object at a dotted path, importing the longest module prefix."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            found: object = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for name in parts[cut:]:
                found = getattr(found, name)
        except AttributeError:
            return None
        return found
    return None


def canonical(path: str) -> str | None:
    """Where the object at ``path`` is documented (the module that defines
    it), if it is public and has a docstring of its own; else None."""
    found = _find(path)
    if found is None or found.__doc__ is None:
        return None
    qualname = getattr(found, "__qualname__", None)
    if qualname is None:  # a module
        where = getattr(found, "__name__", None)
        if not isinstance(where, str) or not where.startswith("mobman_pin"):
            return None
    else:
        if not callable(found) or found.__doc__.startswith(f"{found.__name__}("):  # a dataclass's generated doc
            return None
        where = f"{found.__module__}.{qualname}"
    if not where.startswith("mobman_pin") or any(part.startswith("_") for part in where.split(".")):
        return None
    return where


def _candidates(target: str, module: str) -> list[str]:
    """Where a role's target may live, from the docstring's module outwards."""
    if target.startswith("."):
        package = module.rsplit(".", 1)[0] if not module.endswith("__init__") else module
        return [f"{package}{target}", f"{module}{target}"]
    if target.startswith("mobman_pin"):
        return [target]
    out = []
    parts = module.split(".")
    for cut in range(len(parts), 0, -1):
        out.append(".".join(parts[:cut]) + "." + target)
    return out


def convert(text: str, module: str) -> str:
    """``text`` with each Sphinx role as a Markdown link or code span."""

    def replace(match: re.Match) -> str:
        role, short, target = match.groups()
        target = target.strip()
        shown = target.rsplit(".", 1)[-1] if short else target.lstrip(".")
        if role in LINKED:
            for path in _candidates(target, module):
                where = canonical(path)
                if where is not None:
                    return f"[`{shown}`][{where}]"
        return f"`{shown}`"

    return ROLE.sub(replace, text)


class SphinxRoles(griffe.Extension):
    """Rewrites the roles in every docstring as it is loaded."""

    def on_instance(self, *, node: Any, obj: griffe.Object, agent: Any, **kwargs: Any) -> None:
        if obj.docstring is not None and ":" in obj.docstring.value:
            module = obj.module.path if not obj.is_module else obj.path
            if obj.is_module and obj.filepath and str(obj.filepath).endswith("__init__.py"):
                module = obj.path + ".__init__"
            obj.docstring.value = convert(obj.docstring.value, module)
