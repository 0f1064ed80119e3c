"""The README's and the guide's numbers, from the files that write them.

Every results table of README.md and of the guide's pages (docs/guide/) sits
in a block that names its source::

    <!-- include: docs/reproduction/results.md "The paper's setting" -->
    ...what the source holds...
    <!-- /include -->

A quoted text selects the section of a results file that starts with it
(its paragraph, table and the lines up to the next section); without one,
the whole file. The sources are what ``mobman reproduce`` and the benchmarks
write (committed under docs/ and benchmarks/results/), so the README says
what they measured::

    python docs/includes.py           # rewrite every block from its source
    python docs/includes.py --check   # exit 1, naming the block, where a page differs

tests/test_readme.py runs the check.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this repository's package before an installed one (an editable finder still wins)

from mobman_pin.common.files import read_regular  # noqa: E402  (after the path it is found on)
from mobman_pin.exceptions import FileKindError  # noqa: E402

BLOCK = re.compile(
    r'(?P<open><!-- include: (?P<source>[^ "]+)(?: "(?P<start>[^"]+)")? -->\n)'
    r"(?P<body>.*?)(?P<close><!-- /include -->)",
    re.S,
)


def paragraphs(text: str) -> list[str]:
    return [p.strip("\n") for p in re.split(r"\n\s*\n", text.strip()) if p.strip()]


def section(text: str, start: str) -> str:
    """The section of a results file that starts with ``start``: its
    paragraph, then every paragraph up to the next one that opens a section
    (a paragraph followed by a table) or the file's closing line."""
    parts = paragraphs(text)
    try:
        first = next(i for i, p in enumerate(parts) if p.startswith(start))
    except StopIteration:
        raise LookupError(f"no section starting with {start!r}") from None
    end = first + 1
    while end < len(parts):
        opens = end + 1 < len(parts) and parts[end + 1].startswith("|") and not parts[end].startswith("|")
        if opens or parts[end].startswith("Wall time"):
            break
        end += 1
    return "\n\n".join(parts[first:end])


class IncludeError(Exception):
    """A block that cannot be filled: its page, its opener and why, in one line."""


def read_text(path: Path, name: str) -> str:
    """A page's or a source's text (UTF-8), if it is a regular file: a FIFO
    named as a source would make the check wait forever.

    Raises:
        IncludeError: Not a regular file (a FIFO, a folder), or nothing there.
        OSError, UnicodeDecodeError: It cannot be read as text.
    """
    try:
        data = read_regular(path, name)
    except FileKindError as exc:
        raise IncludeError(f"{name}: cannot be read as text: it {exc.reason}") from None
    return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")  # as read_text reads it


#: Anything that looks like an opener or a closer, to catch a misspelt one.
LOOSE = re.compile(r"<!--\s*/?\s*include\b[^>]*-->")


def source_text(source: str, start: str | None) -> str:
    """The text a block's source gives: the file (inside the repository,
    UTF-8 text) or its section starting with ``start``.

    Raises:
        IncludeError: Outside the repository, missing, not text, or no such section.
    """
    path = (ROOT / source).resolve()
    if ROOT not in path.parents:
        raise IncludeError(f"{source}: outside the repository")
    try:
        text = read_text(path, source)
    except (OSError, UnicodeDecodeError) as exc:
        raise IncludeError(f"{source}: cannot be read as text ({type(exc).__name__}: {exc})") from None
    if start is None:
        return text.strip("\n")
    try:
        return section(text, start)
    except LookupError as exc:
        raise IncludeError(f"{source}: {exc}") from None


def generated(readme: str, page: str = "README.md") -> tuple[str, list[str]]:
    """The page's text with every block filled from its source, and the
    blocks that changed.

    Raises:
        IncludeError: A block cannot be filled, an opener has no closer
            before the next opener, or a marker is misspelt.
    """
    changed = []
    blocks = list(BLOCK.finditer(readme))
    for match in blocks:
        if "<!-- include:" in match["body"]:
            line = readme.count("\n", 0, match.start()) + 1
            raise IncludeError(f"{page}:{line}: this block has no <!-- /include --> before the next opener")
        if match["start"] is not None and not match["start"].strip():
            raise IncludeError(f"{page}: {match['open'].strip()} has an empty section text")
    well_formed = {m.start() for m in blocks} | {m.start("close") for m in blocks}
    for marker in LOOSE.finditer(readme):
        if marker.start() not in well_formed:
            line = readme.count("\n", 0, marker.start()) + 1
            raise IncludeError(f"{page}:{line}: {marker.group(0)!r} is not a block's opener or closer")

    def fill(match: re.Match) -> str:
        try:
            body = source_text(match["source"], match["start"]) + "\n"
        except IncludeError as exc:
            raise IncludeError(f"{page}: {match['open'].strip()}: {exc}") from None
        if body != match["body"]:
            changed.append(f'{match["source"]} "{match["start"] or ""}"')
        return match["open"] + body + match["close"]

    return BLOCK.sub(fill, readme), changed


def pages() -> list[Path]:
    """The pages whose blocks are generated: README.md and the guide's."""
    return [ROOT / "README.md", *sorted((ROOT / "docs" / "guide").glob("*.md"))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 where a page differs")
    args = parser.parse_args(argv)
    updates, differs = {}, 0
    try:  # every page resolved before any is written
        for path in pages():
            name = str(path.relative_to(ROOT))
            text, changed = generated(read_text(path, name), name)
            if changed:
                updates[path] = (text, changed)
    except IncludeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for path, (text, changed) in updates.items():
        name = path.relative_to(ROOT)
        if args.check:
            for block in changed:
                print(f"{name}: the block from {block} differs from its source", file=sys.stderr)
            differs += len(changed)
        else:
            temporary = path.with_suffix(".md.tmp")
            temporary.write_text(text, encoding="utf-8")
            temporary.replace(path)  # atomic: the page is whole, old or new
            print(f"{name}: {len(changed)} block(s) rewritten")
    return 1 if args.check and differs else 0


if __name__ == "__main__":
    sys.exit(main())
