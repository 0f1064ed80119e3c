"""Figures of section 5 (figures 3-8) and the end-effector path.

Needs matplotlib (``pip install mobman_pin[plots]``); drawing is kept out of
the simulation: every function takes finished results and writes a PNG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import MobmanError
from .result import SimulationResult, atomic_write


def pyplot():
    """matplotlib's pyplot on the Agg backend (files only, no display).

    Raises:
        MobmanError: matplotlib is not installed.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise MobmanError("plots need matplotlib: pip install 'mobman_pin[plots]'") from exc
    return plt


def save_figure(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` as a PNG (atomically, 110 dpi) and close it; returns the path."""
    atomic_write(Path(path), lambda handle: fig.savefig(handle, format="png", dpi=110), binary=True)
    pyplot().close(fig)
    return Path(path)


def _labels(result: SimulationResult) -> list[str]:
    names = {
        "right_wheel_joint": "right wheel",
        "left_wheel_joint": "left wheel",
        "arm_joint_1": "joint 1",
        "arm_joint_2": "joint 2",
    }
    return [names.get(n, n) for n in result.joint_names]


def _per_joint_figure(result: SimulationResult, title: str, draw, path: Path) -> Path:
    """One panel per actuated joint; ``draw(ax, i)`` fills panel i."""
    plt = pyplot()
    k = result.tau.shape[1]
    fig, axes = plt.subplots(k, 1, figsize=(8, 1.6 * k + 1), sharex=True)
    axes = np.atleast_1d(axes)
    for i, (ax, label) in enumerate(zip(axes, _labels(result))):
        draw(ax, i)
        ax.set_ylabel(f"{label}\n[N m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    _legend_above(fig, axes[0], title)
    return save_figure(fig, path)


def _legend_above(fig, ax, title: str) -> None:
    """The title, then ``ax``'s legend in one row under it, outside every
    panel, so no curve is hidden behind it."""
    handles, labels = ax.get_legend_handles_labels()
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 0.94 if labels else 0.98))
    if labels:
        top = fig.subplotpars.top
        fig.legend(
            handles, labels, loc="lower center", bbox_to_anchor=(0.5, top), ncol=len(labels), fontsize=8, frameon=False
        )


def plot_disturbances(result: SimulationResult, path: Path, title: str) -> Path:
    """Figures 3 and 6: the disturbance torques at the wheels and joints,
    with the observer's estimate where there is one."""

    def draw(ax, i):
        ax.plot(result.t, result.d[:, i], color="black", lw=1.0, label="applied d")
        series = [result.d[:, i]]
        if np.any(result.d_hat[:, i]):
            ax.plot(
                result.t,
                result.d_hat[:, i],
                color="tab:red",
                lw=0.9,
                ls="--",
                label="DOB estimate (disturbance + model error)",
            )
            series.append(result.d_hat[:, i])
        # scale to t >= 1 s: the estimate's start-up spike would hide the rest
        late = result.t >= min(1.0, result.t[-1])
        low = min(s[late].min() for s in series)
        high = max(s[late].max() for s in series)
        pad = 0.15 * max(high - low, 1e-3)
        ax.set_ylim(low - pad, high + pad)

    return _per_joint_figure(result, title, draw, path)


COLORS = (
    "tab:blue",
    "tab:red",
    "tab:green",
    "tab:purple",
    "tab:orange",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)


def styles(n: int) -> list[tuple[str, str]]:
    """(color, line style) for n curves: :data:`COLORS` in turn, solid, then
    again dashed, then dotted, so that no two of up to 30 curves look alike."""
    dashes = ("-", "--", ":")
    return [(COLORS[i % len(COLORS)], dashes[(i // len(COLORS)) % len(dashes)]) for i in range(n)]


def plot_tracking_errors(
    results: dict[str, SimulationResult], path: Path, title: str, window_start: float, axes_shown: str = "xy"
) -> Path:
    """Figures 4 and 7: end-effector tracking error in x and y (``axes_shown
    = "xyz"`` adds z) of each run (PD against PD-DOB), over the whole run and
    zoomed on the window after the transient."""
    plt = pyplot()
    fig, axes = plt.subplots(len(axes_shown), 2, figsize=(11, 3 * len(axes_shown)), sharex="col")
    for row, axis in enumerate(axes_shown):
        for col, start in enumerate((0.0, window_start)):
            ax = axes[row, col]
            for (label, result), color in zip(results.items(), COLORS):
                mask = result.window(start)
                ax.plot(result.t[mask], 1e3 * result.ee_error[mask, row], color=color, lw=1.0, label=label)
            ax.set_ylabel(f"e_{axis} [mm]")
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("whole run")
    axes[0, 1].set_title(f"after the transient (t >= {window_start:g} s)")
    axes[0, 0].legend(loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_torques(results: dict[str, SimulationResult], path: Path, title: str, window_start: float) -> Path:
    """Figures 5 and 8: torques at the wheels and joints of each run (PD and
    PD-DOB) after the initial transient (whose peaks are in the results table)."""

    def draw(ax, i):
        for (name, result), color in zip(results.items(), COLORS):
            mask = result.window(window_start)
            ax.plot(result.t[mask], result.tau[mask, i], color=color, lw=0.9, label=name)

    return _per_joint_figure(next(iter(results.values())), title, draw, path)


def plot_joint_positions(
    result: SimulationResult,
    angles: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    names: list[str],
    path: Path,
    title: str,
) -> Path:
    """The arm's joint positions (N, n_arm) [rad] against their URDF limits."""
    plt = pyplot()
    n = angles.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.35 * n + 1), sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(result.t, angles[:, i], color="tab:red", lw=1.0, label="joint position")
        for limit in (lower[i], upper[i]):
            if np.isfinite(limit):
                ax.axhline(limit, color="black", lw=1.0, ls="--", label="URDF limit" if limit == lower[i] else None)
        ax.set_ylabel(f"{names[i]}\n[rad]", fontsize=8)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="upper right", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_paths(results: dict[str, SimulationResult], path: Path, title: str) -> Path:
    """Desired and actual end-effector paths in the plane, and the platform."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    first = next(iter(results.values()))
    ax.plot(first.ee_des[:, 0], first.ee_des[:, 1], color="black", lw=2.5, alpha=0.35, label="desired end effector")
    for (label, result), color in zip(results.items(), COLORS):
        ax.plot(result.ee[:, 0], result.ee[:, 1], color=color, lw=1.0, label=f"end effector, {label}")
    ax.plot(first.q[:, 0], first.q[:, 1], color="gray", lw=0.8, ls=":", label="platform P0")
    ax.plot(*first.ee[0, :2], "o", color="black", ms=5, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)
