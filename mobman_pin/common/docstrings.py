"""The documented attributes of the package's records, read from their
docstrings' ``Attributes:`` sections (Google style), so that what a key
means and its unit have one source: the record's docstring.
"""

from __future__ import annotations

import inspect
import re

_ENTRY = re.compile(r"^(\s+)([a-z_][a-z0-9_]*(?:, [a-z_][a-z0-9_]*)*):\s*(.*)$")


def attribute_docs(cls: type) -> dict[str, str]:
    """Each attribute's text in ``cls``'s ``Attributes:`` section, on one
    line; names documented together (``rms_ex, rms_ey: ...``) share it."""
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:") + 1
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    names: list[str] = []
    indent = None
    for line in lines[start:]:
        if line.strip() and not line.startswith(" "):
            break  # the next section
        match = _ENTRY.match(line)
        if match and (indent is None or len(match.group(1)) == indent):
            indent = len(match.group(1))
            names = match.group(2).split(", ")
            for name in names:
                out[name] = match.group(3).strip()
        elif line.strip() and names:
            for name in names:
                out[name] = f"{out[name]} {line.strip()}"
    return out


def unit(text: str) -> str | None:
    """The unit an attribute's text gives, its first ``[...]`` (``[N m]``,
    ``[-]``, ``[1/s]``), or None."""
    match = re.search(r"\[([^\]]+)\]", text)
    return match.group(1) if match else None
