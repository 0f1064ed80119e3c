"""The README a newcomer reads: short, its numbers those of the files that
hold them, its snippet and links working."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def includes():
    spec = importlib.util.spec_from_file_location("includes", ROOT / "docs" / "includes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_is_short():
    assert len(README.read_text().splitlines()) <= 250


def test_every_generated_block_is_its_source():
    """The README's and the guide's tables are those of the files reproduce
    and the benchmarks wrote (python docs/includes.py rewrites them)."""
    module = includes()
    for page in module.pages():
        _, changed = module.generated(page.read_text())
        assert changed == [], f"{page.relative_to(ROOT)}: {changed}; run python docs/includes.py"
    text = README.read_text()
    assert len(module.BLOCK.findall(text)) >= 3  # the paper's, the physical robot's and TIAGo's tables at least


def test_the_check_sees_a_number_typed_by_hand():
    module = includes()
    text = README.read_text()
    changed_digit = re.sub(r"(\| vibratory \| PD \| )(\d)", lambda m: m[1] + str((int(m[2]) + 1) % 10), text, count=1)
    assert changed_digit != text
    _, changed = module.generated(changed_digit)
    assert changed == ['docs/reproduction/results.md "The paper\'s setting"']
    done = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "includes.py"), "--check"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr


def test_a_section_ends_where_the_next_begins():
    module = includes()
    text = "A first.\n\n| a |\n|---|\n| 1 |\n\nRatio 2.\n\nB second.\n\n| b |\n|---|\n\nWall time 3 s.\n"
    assert module.section(text, "A first") == "A first.\n\n| a |\n|---|\n| 1 |\n\nRatio 2."
    assert module.section(text, "B second") == "B second.\n\n| b |\n|---|"
    assert module.section(text, "Wall time") == "Wall time 3 s."


def test_the_python_snippet_runs(tmp_path):
    text = README.read_text()
    snippet = text.split("## From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    done = subprocess.run(
        [sys.executable, "-c", snippet],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )
    assert done.returncode == 0, done.stderr
    assert re.match(r"max \|e_x\| = \d+\.\d\d mm, max \|e_y\| = \d+\.\d\d mm", done.stdout)
    assert (tmp_path / "run.npz").exists()
    imports = [line for line in snippet.splitlines() if line.startswith(("import ", "from "))]
    assert imports == ["import numpy as np", "import mobman_pin as mp"], imports  # the public API is enough


def test_every_relative_link_and_image_exists():
    for page in [README, *sorted((ROOT / "docs" / "guide").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.relative_to(ROOT)}: {target}"


def test_the_guides_sweep_snippet_runs_as_a_script(tmp_path):
    """Pasted into a file and run from another folder: the guard keeps Dask's
    worker processes from running it again, the shipped sweep is found."""
    text = (ROOT / "docs" / "guide" / "sweeps.md").read_text()
    snippet = next(block for block in text.split("```python\n")[1:] if "__main__" in block).split("```", 1)[0]
    script = tmp_path / "sweep_small.py"
    script.write_text(snippet)
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "| PD-DOB | 4 |" in done.stdout and "Traceback" not in done.stderr


def test_a_bad_block_is_one_error_naming_its_page_and_nothing_is_written(tmp_path):
    """A source outside the repository, a missing file, a section that is not
    there, an opener without its closer, a misspelt marker."""
    module = includes()
    cases = {
        "<!-- include: ../../etc/passwd -->\nx\n<!-- /include -->\n": "outside the repository",
        "<!-- include: docs/no_such.md -->\nx\n<!-- /include -->\n": "cannot be read as text",
        '<!-- include: docs/reproduction/results.md "No such section" -->\nx\n<!-- /include -->\n': "no section",
        "<!-- include: docs/reproduction/tuning.md -->\nkept\n"
        '<!-- include: docs/reproduction/results.md "Wall time" -->\nx\n<!-- /include -->\n': "no <!-- /include -->",
        "<!--  include: docs/reproduction/tuning.md -->\nx\n<!-- /include -->\n": "is not a block's opener",
    }
    for text, reason in cases.items():
        with pytest.raises(module.IncludeError, match=re.escape(reason)) as info:
            module.generated(text, "page.md")
        assert str(info.value).startswith("page.md") and "\n" not in str(info.value)
    # the command resolves every page before writing any: a bad guide page leaves README.md as it was
    before = README.read_bytes()
    bad = ROOT / "docs" / "guide" / "zz_bad_block.md"
    bad.write_text("<!-- include: docs/no_such.md -->\nx\n<!-- /include -->\n")
    try:
        assert module.main([]) == 1
    finally:
        bad.unlink()
    assert README.read_bytes() == before


def simulate_lines(text: str) -> list[str]:
    """The ``mobman simulate`` lines of a page's bash blocks, comments cut."""
    blocks = [block.split("```", 1)[0] for block in text.split("```bash\n")[1:]]
    return [
        line.split("#", 1)[0].strip()
        for block in blocks
        for line in block.splitlines()
        if line.strip().startswith("mobman simulate ")
    ]


def written_files(line: str) -> tuple[str, str]:
    """(folder, stem) a ``mobman simulate`` line writes: --out (default runs),
    and the scenario's name (a shipped one's name is its file's)."""
    import shlex

    words = shlex.split(line)[2:]
    out = words[words.index("--out") + 1] if "--out" in words else "runs"
    return out.rstrip("/"), Path(words[0]).stem


def test_no_simulate_line_overwrites_another_ones_files():
    for page in (README, ROOT / "docs" / "getting-started.md"):
        lines = simulate_lines(page.read_text())
        assert len(lines) >= 2, page
        targets = [written_files(line) for line in lines]
        assert len(set(targets)) == len(targets), f"{page.relative_to(ROOT)}: {lines}"
    assert written_files("mobman simulate paper_impact --set a=b") == written_files(
        "mobman simulate x/paper_impact.toml"
    )


def test_the_readme_says_how_long_the_suite_takes():
    text = " ".join(README.read_text().split())  # the sentence may wrap
    assert re.search(r"The whole suite takes about \d+(\.\d+)? minutes on two cores", text)


def test_gitignore_points_to_sections_that_exist():
    """Each ``(FILE.md, "Section")`` a .gitignore comment names is a heading of that page."""
    comments = [line for line in (ROOT / ".gitignore").read_text().splitlines() if line.startswith("#")]
    pointers = [p for line in comments for p in re.findall(r'([\w./-]+\.md), "([^"]+)"', line)]
    assert len(pointers) >= 2, comments
    for name, heading in pointers:
        page = ROOT / name
        assert page.is_file(), name
        headings = [h.strip() for h in re.findall(r"^#+ (.+)$", page.read_text(), re.M)]
        assert heading in headings, f".gitignore points to {name}, {heading!r}: not a heading there"
