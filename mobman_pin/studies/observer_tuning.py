"""Observer tuning under measurement noise: the bandwidth trade-off.

For each observer order (1: the paper's filter, 2: two cascaded stages) and
each bandwidth l (the same on every joint), run a scenario (by default the
physical robot's impact scenario) and record the max tracking error after
the transient and the torque noise the loop injects (RMS of the commanded
torque above :data:`~mobman_pin.results.metrics.NOISE_CUTOFF`). Too slow an observer
lets the disturbance through; too fast a one lets the sensors' noise through
into the torque. The best bandwidth of each order is the largest whose torque
noise stays within a budget: :data:`NOISE_BUDGET` times that of PD alone (the
noise the PD loop's derivative term injects whatever the observer).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

from ..control.observer import paper_observer_gains
from ..results.result import atomic_write
from ..results.tables import markdown_table
from ..scenario.experiment import run
from ..scenario.records import ObserverSettings, Scenario
from .pool import Pool, RunProgress
from .reproduce_runs import task_robot

#: Observer bandwidths of the study [1/s].
BANDWIDTHS: tuple[float, ...] = (5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0)

#: The torque noise a tuned observer may add, as a multiple of PD's own.
NOISE_BUDGET: float = 2.0


@dataclass(frozen=True)
class TuningPoint:
    """One run of the study.

    Attributes:
        order: Observer order (1 or 2; 0 for PD without observer).
        bandwidth: l on every joint [1/s] (0 for PD).
        max_error: max(|e_x|, |e_y|) after the transient [m].
        rms_error: RMS of |e| after the transient [m].
        torque_noise: RMS of the commanded torque above the noise cut-off [N m].
    """

    order: int
    bandwidth: float
    max_error: float
    rms_error: float
    torque_noise: float


def study_run(scenario: Scenario, robot, progress) -> dict:
    """One run of a tuning study: its metrics, with ``max_error``, the
    larger of max |e_x| and |e_y| [m]; a signal stops the study
    (KeyboardInterrupt), as reproduce stops."""
    result = run(scenario, robot, progress)
    if result.partial:
        raise KeyboardInterrupt
    m = result.metadata["metrics"]
    return {**m, "max_error": max(m["max_abs_ex"], m["max_abs_ey"])}


def _point(order: int, bandwidth: float, scenario: Scenario, progress=None) -> TuningPoint:
    """One run of the study (a pool's task)."""
    m = study_run(scenario, task_robot(scenario.robot), progress)
    return TuningPoint(order, bandwidth, m["max_error"], m["rms_norm"], m["torque_noise"])


def observer_tuning(
    scenario: Scenario,
    bandwidths=BANDWIDTHS,
    progress: RunProgress | None = None,
) -> dict:
    """Run the study on ``scenario`` (its observer settings are replaced),
    in this process (``progress``: per-run callbacks).

    Returns:
        {"points": [TuningPoint as dict], "pd": PD's point, "budget_Nm": the
        noise budget, "best": {order: best point or None}, "paper_gains":
        the paper's L at this control period}.
    """
    return plan_observer_tuning(Pool(per_run=progress), scenario, bandwidths)()


def plan_observer_tuning(pool: Pool, scenario: Scenario, bandwidths=BANDWIDTHS) -> Callable[[], dict]:
    """Hand the study's runs to ``pool``; returns what collects them into
    :func:`observer_tuning`'s dict."""
    k, dt = scenario.k, scenario.timing.dt_control

    def submit(order: int, bandwidth: float, variant: Scenario, label: str):
        return pool.submit(_point, order, bandwidth, variant, label=label, seconds=variant.timing.duration)

    pd_future = submit(0, 0.0, scenario.replace(observer=ObserverSettings("off")), "tuning PD")
    futures = []
    for order in (1, 2):
        for bandwidth in bandwidths:
            observer = ObserverSettings(
                scenario.observer.form if scenario.observer.form != "off" else "momentum",
                (float(bandwidth),) * k,
                order,
            )
            futures.append(
                submit(
                    order,
                    float(bandwidth),
                    scenario.replace(observer=observer),
                    f"tuning order {order}, l = {bandwidth:g}",
                )
            )

    def finish() -> dict:
        pd = pd_future.result()
        points = [f.result() for f in futures]
        budget = NOISE_BUDGET * pd.torque_noise
        best = {}
        for order in (1, 2):
            within = [p for p in points if p.order == order and p.torque_noise <= budget]
            best[order] = asdict(max(within, key=lambda p: p.bandwidth)) if within else None
        return {
            "scenario": scenario.name,
            "points": [asdict(p) for p in points],
            "pd": asdict(pd),
            "budget_Nm": budget,
            "noise_budget_factor": NOISE_BUDGET,
            "best": best,
            "paper_gains": paper_observer_gains(dt, k - 2).tolist(),
        }

    return finish


def tuning_table(study: dict) -> str:
    """The study as a markdown table, the best bandwidths marked."""
    lines = [
        f"Observer tuning on `{study['scenario']}`: max tracking error after the transient and torque noise "
        f"(RMS above the noise cut-off); budget {study['noise_budget_factor']:g} x PD's "
        f"{study['pd']['torque_noise']:.3f} N m = {study['budget_Nm']:.3f} N m.",
        "",
    ]
    by = {(p["order"], p["bandwidth"]): p for p in study["points"]}
    cells = []
    for bandwidth in sorted({p["bandwidth"] for p in study["points"]}):
        row = [f"{bandwidth:g}"]
        for order in (1, 2):
            p = by[(order, bandwidth)]
            mark = " **(best)**" if study["best"][order] and study["best"][order]["bandwidth"] == bandwidth else ""
            row += [f"{1e3 * p['max_error']:.2f}{mark}", f"{p['torque_noise']:.3f}"]
        cells.append(row)
    pd = study["pd"]
    cells.append(["PD, no observer", f"{1e3 * pd['max_error']:.2f}", f"{pd['torque_noise']:.3f}", "", ""])
    lines += markdown_table(
        [
            "bandwidth l [1/s]",
            "order 1: max abs e [mm]",
            "order 1: torque noise [N m]",
            "order 2: max abs e [mm]",
            "order 2: torque noise [N m]",
        ],
        cells,
    )
    return "\n".join(lines)


def plot_tuning(study: dict, path: str | Path) -> Path:
    """Two panels against the bandwidth (log axes): max tracking error and
    torque noise, both orders, the best bandwidths, the budget and the paper's
    gains marked."""
    from ..results.plots import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = {1: "tab:red", 2: "tab:green"}
    for order in (1, 2):
        pts = [p for p in study["points"] if p["order"] == order]
        bandwidths = [p["bandwidth"] for p in pts]
        label = "first order (the paper's)" if order == 1 else "second order (two cascaded stages)"
        axes[0].loglog(bandwidths, [1e3 * p["max_error"] for p in pts], "o-", color=colors[order], label=label)
        axes[1].loglog(bandwidths, [p["torque_noise"] for p in pts], "o-", color=colors[order], label=label)
        best = study["best"][order]
        if best:
            axes[0].loglog(
                best["bandwidth"], 1e3 * best["max_error"], "*", ms=16, color=colors[order], markeredgecolor="black"
            )
            axes[1].loglog(
                best["bandwidth"], best["torque_noise"], "*", ms=16, color=colors[order], markeredgecolor="black"
            )
    axes[0].axhline(1e3 * study["pd"]["max_error"], color="tab:blue", ls=":", label="PD, no observer")
    axes[1].axhline(study["pd"]["torque_noise"], color="tab:blue", ls=":", label="PD, no observer")
    axes[1].axhline(
        study["budget_Nm"], color="black", ls="--", lw=0.8, label=f"budget: {study['noise_budget_factor']:g} x PD"
    )
    # the paper's L: 0.02 per sample at the wheels, 0.1 at the arm joints (20 and 100 1/s at 1 ms)
    gains = study["paper_gains"]
    marks = (
        {gains[0]: "paper's l, wheels", gains[-1]: "paper's l, arm"}
        if gains[0] != gains[-1]
        else {gains[0]: "paper's l"}
    )
    for gain, name in marks.items():
        for ax in axes:
            ax.axvline(gain, color="gray", lw=0.8, alpha=0.6)
        axes[0].text(gain, axes[0].get_ylim()[0], f" {name}", color="dimgray", fontsize=8, va="bottom", rotation=90)
    from matplotlib.ticker import LogLocator, ScalarFormatter

    for ax in axes:  # plain numbers on the log axes (0.6, not 6 x 10^-1)
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(ScalarFormatter())
            axis.set_minor_formatter(ScalarFormatter())
        ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    axes[0].set_ylabel("max abs tracking error after the transient [mm]")
    axes[1].set_ylabel("torque noise, RMS above the cut-off [N m]")
    for ax in axes:
        ax.set_xlabel("observer bandwidth l [1/s], every joint")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle("Observer bandwidth under the physical robot's sensors (* best within the noise budget)")
    fig.tight_layout()
    return save_figure(fig, Path(path))


def write_study(study: dict, folder: str | Path) -> dict[str, Path]:
    """Write tuning.png, tuning.md and tuning.json into folder (atomically)."""
    from ..results.result import write_json

    folder = Path(folder)
    paths = {
        "figure": plot_tuning(study, folder / "tuning.png"),
        "table": folder / "tuning.md",
        "json": folder / "tuning.json",
    }
    atomic_write(paths["table"], lambda h: h.write(tuning_table(study) + "\n"), binary=False)
    write_json(paths["json"], study)
    return paths
