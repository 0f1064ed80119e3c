"""What the tests comparing two implementations of one loop share: the
module-level requirement of the compiled core, the marker of the tests that
need mujoco, and the per-series difference of two results."""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

from mobman_pin.compiled import bridge as core
from mobman_pin.results.result import SERIES

#: Skips a test without mujoco, or fails it where MOBMAN_PIN_REQUIRE_MUJOCO=1
#: (the CI installs the test extra, which brings mujoco).
needs_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None and os.environ.get("MOBMAN_PIN_REQUIRE_MUJOCO") != "1",
    reason="mujoco is not installed (pip install 'mobman_pin[mujoco]'); MOBMAN_PIN_REQUIRE_MUJOCO=1 fails instead",
)


def require_core() -> None:
    """Skip the calling test module without a usable compiled core, or fail
    it where ``MOBMAN_PIN_REQUIRE_CORE=1`` (CI) says the core must be there."""
    if core.available():
        return
    if os.environ.get("MOBMAN_PIN_REQUIRE_CORE") == "1":
        raise RuntimeError(f"MOBMAN_PIN_REQUIRE_CORE=1 but the compiled core is not usable: {core.status()}")
    pytest.skip(f"the compiled core is not usable: {core.status()}", allow_module_level=True)


def relative_differences(a, b, series: tuple[str, ...] = SERIES) -> dict[str, float]:
    """max |a - b| / max |a| per series of two results (the absolute
    difference of a series that is 0 in ``a``); the NaNs (outputs not yet
    stored) must stand in the same places, and a series empty or all NaN
    in both is left out."""
    out = {}
    for name in series:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, (name, x.shape, y.shape)
        if x.size == 0:
            continue
        assert np.array_equal(np.isnan(x), np.isnan(y)), f"{name}: NaN in different places"
        if np.all(np.isnan(x)):
            continue
        difference = float(np.nanmax(np.abs(x - y)))
        scale = float(np.nanmax(np.abs(x)))
        out[name] = difference / scale if scale > 0 else difference
    return out
