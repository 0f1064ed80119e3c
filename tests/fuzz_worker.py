"""A child process that runs ``mobman`` command lines one after the other,
for the whole-file fuzz campaign (tests/test_fuzz_files.py).

Reads one JSON list of arguments per line on stdin, runs ``cli.main`` on it
in this process with file descriptors 1 and 2 redirected (urdfdom and other
C++ code write to them directly), and answers one JSON line per case:
``{"status", "stdout", "stderr"}``. At the end of stdin it answers
``{"max_rss_bytes"}``, its own peak resident memory. Importing the package
once keeps a case at the cost of the command itself.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile


def run_case(argv: list[str]) -> dict:
    from mobman_pin.cli import main

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse refusing an argument
            status = exc.code if isinstance(exc.code, int) else 2
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
        out.seek(0)
        err.seek(0)
        return {
            "status": status,
            "stdout": out.read().decode("utf-8", "replace")[-2000:],
            "stderr": err.read().decode("utf-8", "replace")[-4000:],
        }


def serve(answers) -> None:
    for line in sys.stdin:
        answers.write(json.dumps(run_case(json.loads(line))) + "\n")
        answers.flush()
    answers.write(json.dumps({"max_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}) + "\n")
    answers.flush()


if __name__ == "__main__":
    # answers go to a duplicate of the original stdout, which the cases never see
    serve(os.fdopen(os.dup(1), "w", encoding="utf-8"))
