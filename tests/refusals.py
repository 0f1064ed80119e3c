"""What every refused command must look like (the package's promise for bad
input): exit status 2, exactly one ``mobman: error:`` line on stderr, no
traceback."""

from __future__ import annotations

import re


def assert_one_error_line(status: int, err: str, pattern: str | None = None, label: str = "") -> str:
    """Check a refused command's status and stderr; returns its one line.

    Args:
        status: The command's exit status.
        err: Everything it wrote on stderr.
        pattern: A regular expression the line must contain, or None.
        label: The case's name, for the failure message.
    """
    assert status == 2, (label, status, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mobman: error: "), (label, err)
    if pattern is not None:
        assert re.search(pattern, lines[0]), (label, lines[0])
    assert "Traceback" not in err, (label, err)
    return lines[0]
