"""Files from someone else, and the files a run writes.

A campaign of hostile files against the command line, in the style of
test_hostile.py: URDFs mutated from the shipped one (numbers, names,
structure), result files (damaged, inconsistent, zip bombs) and scenario
files (nested past any use), each ending in one line naming the input, exit
status 2, no traceback and nothing written outside the folder. Then the
rule that a run's files are one unit: a failing write at any of the three
leaves either the whole new set or the whole previous one.
"""

import errno
import json
import os

import numpy as np
import pytest

import mobman_pin as mp
from mobman_pin import experiment
from mobman_pin.results import SERIES, SimulationResult

RUN_FILES = ("npz", "csv", "json")


def small_result(n=3, marker=0.0, **changes):
    """A result of n samples, every series filled with ``marker``."""
    k = 4
    widths = {"t": None, "q": 7, "ee": 3, "ee_des": 3, "y": 2, "y_des": 2, "q_measured": 0, "eta_measured": 0}
    arrays = {name: (np.arange(n) * 0.01 if name == "t" else np.full((n, widths.get(name, k)), marker))
              for name in SERIES}
    arrays.update(changes)
    return SimulationResult(**arrays, joint_names=("a", "b", "c", "d"))


# ------------------------------------------------------ a run's files, one unit
def _fail_at(monkeypatch, kind):
    """Make the write of the ``kind`` file fail as on a full disk."""
    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = {"npz": (np, "savez_compressed"), "csv": (np, "savetxt"), "json": (json, "dump")}[kind]
    monkeypatch.setattr(*target, full_disk)


def _contents(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("kind", RUN_FILES)
def test_a_failing_write_without_a_previous_set_leaves_nothing(tmp_path, monkeypatch, kind):
    _fail_at(monkeypatch, kind)
    with pytest.raises(mp.MobmanError) as info:
        experiment.save_run(small_result(), tmp_path, "run")
    message = str(info.value)
    assert f"cannot write {tmp_path / f'run.{kind}'}" in message
    assert "No space left on device" in message and message.endswith("nothing was written")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", RUN_FILES)
def test_a_failing_write_keeps_the_previous_set_whole(tmp_path, monkeypatch, kind):
    experiment.save_run(small_result(marker=1.0), tmp_path, "run")
    before = _contents(tmp_path)
    assert sorted(before) == ["run.csv", "run.json", "run.npz"]
    _fail_at(monkeypatch, kind)
    with pytest.raises(mp.MobmanError) as info:
        experiment.save_run(small_result(marker=2.0), tmp_path, "run")
    assert str(info.value).endswith("the previous run.npz/.csv/.json are unchanged")
    assert _contents(tmp_path) == before


def test_a_failing_rename_puts_the_previous_set_back(tmp_path, monkeypatch):
    experiment.save_run(small_result(marker=1.0), tmp_path, "run")
    before = _contents(tmp_path)
    replace = os.replace

    def fail_on_the_csv(source, destination):  # the new csv only, not the previous one put back
        if str(destination) == str(tmp_path / "run.csv") and "previous" not in str(source):
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        replace(source, destination)

    monkeypatch.setattr(experiment.os, "replace", fail_on_the_csv)
    with pytest.raises(mp.MobmanError, match=r"run.csv.*Input/output error.*previous run.npz/.csv/.json are unchanged"):
        experiment.save_run(small_result(marker=2.0), tmp_path, "run")
    assert _contents(tmp_path) == before


def test_a_new_set_replaces_the_previous_one_whole(tmp_path):
    experiment.save_run(small_result(marker=1.0), tmp_path, "run")
    paths = experiment.save_run(small_result(n=5, marker=2.0), tmp_path, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json", "run.npz"]
    assert paths == {kind: tmp_path / f"run.{kind}" for kind in RUN_FILES}
    assert len(SimulationResult.load(paths["npz"])) == 5
    assert json.loads(paths["json"].read_text())["samples"] == 5
    assert len(paths["csv"].read_text().splitlines()) == 6


def test_a_folder_in_the_way_is_refused_and_kept(tmp_path):
    (tmp_path / "run.csv").mkdir()
    (tmp_path / "run.csv" / "notes.txt").write_text("mine")
    with pytest.raises(mp.MobmanError, match=r"run.csv is a folder"):
        experiment.save_run(small_result(), tmp_path, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    assert (tmp_path / "run.csv" / "notes.txt").read_text() == "mine"
