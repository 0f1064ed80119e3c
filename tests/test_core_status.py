"""What ``mobman info`` says of the compiled core when a checkout shadows the
installed package: ``python -m mobman_pin`` from the root of a checkout after
``pip install .`` imports the checkout, which has no ``_core``, while the
installed package beside it has one. The installs here are folders built in
tmp_path the way pip lays them out (a package folder and its ``.dist-info``
with a RECORD), found through ``importlib.metadata`` as a real one is."""

import json
import sys

import pytest

from mobman_pin.compiled import bridge as core

CORE_FILE = "_core.cpython-311-x86_64-linux-gnu.so"


def installed(site, core_file=True, editable=None):
    """A distribution of mobman_pin installed into the folder ``site``
    (with its ``_core`` unless not ``core_file``; ``editable``: the checkout
    an editable install serves, whose modules are then not in ``site``)."""
    package, info = site / "mobman_pin", site / "mobman_pin-9.9.dist-info"
    package.mkdir(parents=True)
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mobman_pin\nVersion: 9.9\n")
    files = [] if editable else ["mobman_pin/__init__.py"]
    for name in files:
        (site / name).write_text("")
    if core_file:
        (package / CORE_FILE).write_bytes(b"\x7fELF")
        files.append(f"mobman_pin/{CORE_FILE}")
    if editable is not None:
        (info / "direct_url.json").write_text(
            json.dumps({"dir_info": {"editable": True}, "url": editable.resolve().as_uri()})
        )
        files.append("mobman_pin-9.9.dist-info/direct_url.json")
    (info / "RECORD").write_text("".join(f"{name},,\n" for name in [*files, "mobman_pin-9.9.dist-info/METADATA"]))
    return package


def checkout(root):
    """A source checkout's package folder, without a built core."""
    package = root / "mobman_pin"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    return package


def test_a_checkout_that_shadows_an_installed_core_says_so(tmp_path):
    site, here = tmp_path / "site", checkout(tmp_path / "repo")
    installed(site)
    found = core.shadowed_core(here, [str(site)])
    assert found == core.InstalledCore(site / "mobman_pin" / CORE_FILE)
    message = core.not_built_reason(found, here)
    assert message == (
        f"this checkout ({here}) shadows the installed mobman_pin (in {site / 'mobman_pin'}, which has the core): "
        "run from another folder, use the `mobman` command, or install editable (pip install -e .)"
    )
    assert "not built" not in message and "\n" not in message


def test_nothing_shadowed_is_not_built(tmp_path):
    site, here = tmp_path / "site", checkout(tmp_path / "repo")
    assert core.shadowed_core(here, [str(site)]) is None  # nothing installed
    installed(site, core_file=False)
    assert core.shadowed_core(here, [str(site)]) is None  # installed without a core (no compiler)
    assert core.not_built_reason(None, here) == "not built (pip install . builds it where a C++ compiler is present)"


def test_the_installed_package_itself_is_not_shadowed(tmp_path):
    site = tmp_path / "site"
    package = installed(site)
    (package / CORE_FILE).unlink()  # its RECORD names a core that is gone: not built
    assert core.shadowed_core(package, [str(site)]) is None
    other = tmp_path / "other"
    here = installed(other)
    assert core.shadowed_core(here, [str(other)]) is None  # the core is in the imported folder itself


def test_a_checkout_with_a_core_of_its_own_is_not_shadowed(tmp_path):
    site, here = tmp_path / "site", checkout(tmp_path / "repo")
    installed(site)
    (here / CORE_FILE).write_bytes(b"")  # copied in for development (.gitignore)
    assert core.shadowed_core(here, [str(site)]) is None


def test_an_editable_install_of_another_checkout_is_named(tmp_path):
    site, here = tmp_path / "site", checkout(tmp_path / "wt")
    other = tmp_path / "main repo"  # a space: the URL quotes it
    installed(site, editable=other)
    found = core.shadowed_core(here, [str(site)])
    assert found is not None and found.editable == str(other.resolve()) and not found.same_checkout
    assert f"(an editable install of {other.resolve()}, which has the core)" in core.not_built_reason(found, here)


def test_the_editable_install_of_this_checkout_whose_redirect_did_not_run(tmp_path):
    site, here = tmp_path / "site", checkout(tmp_path / "repo")
    installed(site, editable=here.parent)
    found = core.shadowed_core(here, [str(site)])
    assert found is not None and found.same_checkout
    message = core.not_built_reason(found, here)
    assert message.startswith("the editable install of this checkout has a core") and "shadows" not in message


def test_the_core_status_of_a_shadowing_checkout(tmp_path, monkeypatch):
    """``_load`` (what ``mobman info`` prints) on a checkout without a core,
    an install with one further down ``sys.path``."""
    site, here = tmp_path / "site", checkout(tmp_path / "repo")
    installed(site)
    monkeypatch.setattr(core, "_PACKAGE_DIR", here)
    monkeypatch.setattr(sys, "path", [str(site), *sys.path])
    monkeypatch.delenv(core.CORE_ENV, raising=False)
    monkeypatch.delitem(sys.modules, "mobman_pin._core", raising=False)

    class Missing:
        def find_spec(self, name, path=None, target=None):
            if name == "mobman_pin._core":
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    monkeypatch.setattr(sys, "meta_path", [Missing(), *sys.meta_path])
    module, why = core._load()
    assert module is None and why.startswith(f"this checkout ({here}) shadows the installed mobman_pin")


@pytest.mark.parametrize("record", ["not json", json.dumps([1]), json.dumps({"dir_info": "x"})])
def test_a_broken_direct_url_counts_as_a_regular_install(tmp_path, record):
    site, here = tmp_path / "site", checkout(tmp_path / "repo")
    installed(site, editable=tmp_path / "elsewhere")
    (site / "mobman_pin-9.9.dist-info" / "direct_url.json").write_text(record)
    found = core.shadowed_core(here, [str(site)])
    assert found is not None and found.editable == "" and "shadows" in core.not_built_reason(found, here)
