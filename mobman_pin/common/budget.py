"""Memory budgets: what a request will cost, estimated before it is allocated.

Every request whose size comes from a number a user (or a colleague's file)
chose is estimated first and refused when it would not fit: a run's
recorded samples, a sweep's plan, a result file's declared arrays, a
recording's frames. The budget is a share of the memory available when the
check runs (:data:`BUDGET_SHARE` of ``MemAvailable``), or the number of bytes
given in the environment variable :data:`BUDGET_ENV` (``2G``, ``500M``,
``1500000000``).
"""

from __future__ import annotations

import os
import re

from ..exceptions import MobmanError

#: Environment variable that sets the budget in bytes (suffixes K, M, G, T).
BUDGET_ENV: str = "MOBMAN_PIN_MEMORY_BUDGET"

#: Default budget: this share of the memory available when the check runs.
BUDGET_SHARE: float = 0.5

_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([KMGT]?)i?B?\s*$", re.IGNORECASE)
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


class MemoryBudgetError(MobmanError):
    """A request would take more memory than the budget allows."""

    def __init__(self, what: str, needed: int, budget: int, reduce: str):
        self.what = what
        self.needed = int(needed)
        self.budget = int(budget)
        super().__init__(
            f"{what} would take about {format_bytes(needed)}, more than the memory budget of "
            f"{format_bytes(budget)} ({budget_rule()}): {reduce}"
        )


def format_bytes(n: float) -> str:
    """``1.5 GB``-style size (powers of 1024, one decimal)."""
    n = float(n)
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(n) < 1024 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TB"  # pragma: no cover


def available_memory() -> int:
    """Bytes of memory available now (``MemAvailable`` of /proc/meminfo; the
    physical memory where that cannot be read)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not Linux
        return 8 * 2**30


def parse_size(text: str) -> int:
    """Bytes from ``"2G"``, ``"500M"``, ``"1500000000"``.

    Raises:
        MobmanError: Not a size.
    """
    match = _SIZE.match(text)
    if not match:
        raise MobmanError(f"{BUDGET_ENV} = {text!r}: expected a number of bytes such as 2G, 500M or 1500000000")
    return int(float(match.group(1)) * _UNITS[match.group(2).upper()])


def memory_budget() -> int:
    """The budget in bytes: :data:`BUDGET_ENV` if set, else
    :data:`BUDGET_SHARE` of the available memory."""
    given = os.environ.get(BUDGET_ENV, "").strip()
    if given:
        return parse_size(given)
    return int(BUDGET_SHARE * available_memory())


def budget_rule() -> str:
    """How the budget was chosen, for messages."""
    if os.environ.get(BUDGET_ENV, "").strip():
        return f"set by {BUDGET_ENV}"
    return f"{BUDGET_SHARE:.0%} of the memory available now; {BUDGET_ENV} changes it"


def check_memory(what: str, needed: float, reduce: str) -> None:
    """Refuse a request that would take more than the budget.

    Args:
        what: The request, as the message's subject ("a run of 25000 s").
        needed: Its estimated size [bytes].
        reduce: How to make it smaller, for the message.

    Raises:
        MemoryBudgetError: ``needed`` exceeds :func:`memory_budget`.
    """
    budget = memory_budget()
    if needed > budget:
        raise MemoryBudgetError(what, int(needed), budget, reduce)


# ------------------------------------------------------------------ CPU time
#: Environment variable that sets the CPU-time budget [s] of a simulation a
#: file asks for (a sweep folder's worst run re-simulated by its report).
TIME_BUDGET_ENV: str = "MOBMAN_PIN_TIME_BUDGET"

#: Default CPU-time budget of such a simulation [s].
TIME_BUDGET_SECONDS: float = 600.0

#: CPU time of one plant step at the least [s]: the fastest backend's, the
#: compiled rolling loop on the paper robot (``compiled_step_us`` of
#: benchmarks/results/core.json: 10.3 us; every other backend and robot is
#: slower), so that an estimate from it is a lower bound.
PLANT_STEP_SECONDS: float = 10e-6


class TimeBudgetError(MobmanError):
    """A simulation would take more CPU time than the budget allows."""

    def __init__(self, what: str, needed: float, budget: float, reduce: str):
        self.what = what
        self.needed = float(needed)
        self.budget = float(budget)
        super().__init__(
            f"{what} would take at least {needed:.3g} s of CPU time, more than the budget of {budget:g} s "
            f"({time_budget_rule()}): {reduce}"
        )


def time_budget() -> float:
    """The CPU-time budget [s]: :data:`TIME_BUDGET_ENV` if set, else :data:`TIME_BUDGET_SECONDS`.

    Raises:
        MobmanError: The variable is not a positive number of seconds.
    """
    given = os.environ.get(TIME_BUDGET_ENV, "").strip()
    if not given:
        return TIME_BUDGET_SECONDS
    try:
        seconds = float(given)
    except ValueError:
        seconds = float("nan")
    if not (seconds > 0 and seconds != float("inf")):
        raise MobmanError(f"{TIME_BUDGET_ENV} = {given!r}: expected a positive number of seconds such as 600")
    return seconds


def time_budget_rule() -> str:
    """How the CPU-time budget was chosen, for messages."""
    if os.environ.get(TIME_BUDGET_ENV, "").strip():
        return f"set by {TIME_BUDGET_ENV}"
    return f"the default; {TIME_BUDGET_ENV} changes it"


def check_time(what: str, plant_steps: float, reduce: str) -> None:
    """Refuse a simulation of ``plant_steps`` steps whose CPU time, at
    :data:`PLANT_STEP_SECONDS` a step at the least, exceeds :func:`time_budget`.

    Raises:
        TimeBudgetError: It would.
    """
    needed = float(plant_steps) * PLANT_STEP_SECONDS
    budget = time_budget()
    if not needed <= budget:
        raise TimeBudgetError(what, needed, budget, reduce)
