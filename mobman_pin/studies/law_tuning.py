"""One tuning rule for every control law: the observer study's noise budget.

The observer tuning study (:mod:`mobman_pin.studies.observer_tuning`) picks the disturbance
observer's bandwidth as the largest whose torque noise stays within
:data:`~mobman_pin.studies.observer_tuning.NOISE_BUDGET` times PD's on the physical robot's
encoders. Every alternative law (docs/design.md, section 18) is tuned by the
same rule on the same scenario: each keeps the paper's PD outer loop where it
has one and has one knob, the setting that makes it more aggressive (and
noisier); the knob runs up a fixed grid, and the law takes the largest value
whose run completes with its torque noise within the budget. A law with no
value within the budget takes the least aggressive one, marked so.

The knobs (each grid in the order of growing aggressiveness):

- ``pid``: the integral gain ki [1/s^3] (kp, kd the paper's);
- ``smc``: the boundary layer phi [m/s], thinner and thinner (K = 50 m/s^2:
  the gain inside the layer, K / phi, grows);
- ``super_twisting``: the bound L [m/s^3] its gains are chosen for
  (k1 = 1.5 sqrt(L), k2 = 1.1 L, Levant's rule);
- ``tde``: the inertia estimate's scale s (M_bar = s mu diag M~, larger:
  more of the differenced, noisy acceleration in the torque);
- ``adrc``: the observer's bandwidth omega_o [rad/s] (omega_c = 5 rad/s);
- ``gpi``: the same with the GPI observer of order 2 (``adrc``, ``order = 2``).

``python -m mobman_pin.studies.law_tuning --write`` runs the study and writes the
shipped gains (:data:`TUNED_FILE`) and the comparison sweep's variants
(:data:`SWEEP_FILE`); ``python -m mobman_pin.studies.law_tuning`` prints the table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from typing import Callable

from ..common import locations
from ..control.laws.base import Knob
from ..control.laws.registry import KNOBS as KNOBS
from ..control.laws.tuned import LABELS
from ..control.laws.tuned import tuned_values as tuned_values  # the shipped gains, read where scenarios read them
from ..exceptions import MobmanError, SimulationError, SingularConfigurationError
from ..results.result import atomic_write
from ..results.tables import markdown_table
from ..scenario.files import load_scenario, shipped_scenario, with_values
from ..scenario.records import Scenario
from .observer_tuning import NOISE_BUDGET, study_run
from .pool import Pool, RunProgress
from .reproduce_runs import task_robot

#: The scenario of the study: the physical robot's encoders, delay, limits,
#: lag and friction under impacts, as for the observer.
TUNING_SCENARIO = "physical_impact"

#: The shipped result of the study: each law's tuned ``controller.*`` values.
TUNED_FILE = locations.TUNED_LAWS_FILE

#: The comparison sweep whose variants the study writes.
SWEEP_FILE = locations.SWEEP_DIR / "laws_robustness.toml"


#: Each law's ``controller.law`` by its label: the tables of the tuned
#: gains file (each law's module declares its knobs, ``KNOBS``, in its
#: :class:`~mobman_pin.control.laws.base.LawEntry`).
KINDS: dict[str, str] = LABELS


@dataclass(frozen=True)
class LawPoint:
    """One run of the study.

    Attributes:
        kind: The law (``"PD"`` for the reference run).
        knob: The knob's value (0 for PD).
        completed: Whether the run reached its end.
        max_error: max(|e_x|, |e_y|) after the transient [m] (nan if not completed).
        torque_noise: RMS of the commanded torque above the noise cut-off [N m].
    """

    kind: str
    knob: float
    completed: bool
    max_error: float
    torque_noise: float


def law_values(kind: str, keys: dict) -> dict:
    """The scenario values of a law: its name (``controller.law``), its
    keys, and no observer (a law runs alone, docs/design.md section 18)."""
    return {"controller.law": kind, "observer.form": "off", **{f"controller.{k}": v for k, v in keys.items()}}


def _point(kind: str, knob: float, scenario: Scenario, progress=None) -> LawPoint:
    """One run of the study (a pool's task)."""
    try:
        m = study_run(scenario, task_robot(scenario.robot), progress)
    except (SimulationError, SingularConfigurationError):  # the law lost the robot: not a candidate
        return LawPoint(kind, knob, False, math.nan, math.nan)
    return LawPoint(kind, knob, True, m["max_error"], m["torque_noise"])


def law_tuning(
    scenario: Scenario | None = None,
    knobs: tuple[Knob, ...] = KNOBS,
    progress: RunProgress | None = None,
) -> dict:
    """Run the study (by default on :data:`TUNING_SCENARIO`) in this process
    (``progress``: per-run callbacks).

    Returns:
        {"scenario", "pd": PD's point, "budget_Nm", "noise_budget_factor",
        "laws": {label: {"knob": name, "points": [LawPoint as dict], "best":
        the chosen point, "within_budget": bool, "values": its
        ``controller.*`` keys}}}.
    """
    return plan_law_tuning(Pool(per_run=progress), scenario, knobs)()


def plan_law_tuning(
    pool: Pool, scenario: Scenario | None = None, knobs: tuple[Knob, ...] = KNOBS
) -> Callable[[], dict]:
    """Hand the study's runs to ``pool``; returns what collects them into :func:`law_tuning`'s dict."""
    scenario = scenario or load_scenario(shipped_scenario(TUNING_SCENARIO))
    seconds = scenario.timing.duration
    pd_future = pool.submit(
        _point, "PD", 0.0, with_values(scenario, {"observer.form": "off"}), label="law tuning: PD", seconds=seconds
    )
    futures = {
        knob.label: [
            pool.submit(
                _point,
                knob.label,
                value,
                with_values(scenario, law_values(knob.kind, knob.keys(value))),
                label=f"law tuning: {knob.label} {value:g}",
                seconds=seconds,
            )
            for value in knob.grid
        ]
        for knob in knobs
    }

    def finish() -> dict:
        pd = pd_future.result()
        budget = NOISE_BUDGET * pd.torque_noise
        laws = {}
        for knob in knobs:
            points = [f.result() for f in futures[knob.label]]
            within = [p for p in points if p.completed and p.torque_noise <= budget]
            completed = [p for p in points if p.completed]
            best = within[-1] if within else min(completed, key=lambda p: p.torque_noise) if completed else points[0]
            laws[knob.label] = {
                "knob": knob.name,
                "points": [asdict(p) for p in points],
                "best": asdict(best),
                "within_budget": bool(within),
                "values": knob.keys(best.knob),
            }
        return {
            "scenario": scenario.name,
            "pd": asdict(pd),
            "budget_Nm": budget,
            "noise_budget_factor": NOISE_BUDGET,
            "laws": laws,
        }

    return finish


def law_tuning_table(study: dict) -> list[str]:
    """The study as markdown lines: each law's grid, the chosen value marked."""
    lines = [
        f"Control laws tuned on `{study['scenario']}` to the observer's budget: each knob at its largest value "
        f"whose torque noise stays within {study['noise_budget_factor']:g} x PD's "
        f"{study['pd']['torque_noise']:.3f} N m = {study['budget_Nm']:.3f} N m (max abs e after the transient).",
        "",
    ]
    cells = []
    for label, law in study["laws"].items():
        for p in law["points"]:
            chosen = p["knob"] == law["best"]["knob"]
            mark = (" **(chosen)**" if law["within_budget"] else " **(chosen, over budget)**") if chosen else ""
            error = f"{1e3 * p['max_error']:.2f}" if p["completed"] else "diverged"
            noise = f"{p['torque_noise']:.3f}" if p["completed"] else ""
            cells.append([label, law["knob"], f"{p['knob']:g}{mark}", error, noise])
    pd = study["pd"]
    cells.append(["PD", "", "", f"{1e3 * pd['max_error']:.2f}", f"{pd['torque_noise']:.3f}"])
    return lines + markdown_table(["law", "knob", "value", "max abs e [mm]", "torque noise [N m]"], cells)


def _toml_value(value) -> str:
    """A number or a string as a TOML literal."""
    if isinstance(value, str):
        return json.dumps(value)
    return repr(float(value)) if isinstance(value, float) else str(value)


def tuned_file_text(study: dict) -> str:
    """:data:`TUNED_FILE`'s text: one table of ``controller.*`` keys per law, by label."""
    lines = [
        "# Written by `python -m mobman_pin.studies.law_tuning --write` (do not edit): each law's knob at the",
        f"# largest value whose torque noise on `{study['scenario']}` stays within "
        f"{study['noise_budget_factor']:g} x PD's ({study['budget_Nm']:.4f} N m).",
        "# docs/design.md, section 18; mobman_pin/studies/law_tuning.py states the rule.",
    ]
    for label, law in study["laws"].items():
        note = "" if law["within_budget"] else "  # no value within the budget: the least noisy run"
        lines += ["", f"[{label}]{note}"] + [f"{key} = {_toml_value(v)}" for key, v in law["values"].items()]
    return "\n".join(lines) + "\n"


#: The comparison sweep's header: the robustness sweep's samples, every law as a variant.
SWEEP_HEADER = """# Written by `python -m mobman_pin.studies.law_tuning --write` (do not edit the variants):
# the robustness sweep's 500 samples of the physical robot (masses within
# +-40 %, a payload of 0 to 1 kg, impacts of 1 to 10 N m for 0.05 to 0.5 s,
# a vibration of 0.5 to 10 Hz; mobman_pin/sweeps/paper_robustness.toml) under
# every control law, each with its tuned gains (mobman_pin/tuned_laws.toml:
# the same torque-noise budget), against the paper's PD-DOB.
#
#     python -m mobman_pin sweep laws_robustness --out laws
name = "laws_robustness"
description = "every control law, tuned to one noise budget, on the robustness sweep's samples"
scenario = "physical_combined"
samples = 500
seed = 2026
tolerance = 0.01

[parameters]
"uncertainty.base_mass_scale" = { uniform = [0.6, 1.4] }
"uncertainty.arm_mass_scale" = { uniform = [0.6, 1.4] }
"uncertainty.payload" = { uniform = [0.0, 1.0] }
"disturbance.impact.amplitude" = { uniform = [1.0, 10.0] }
"disturbance.impact.duration" = { uniform = [0.05, 0.5] }
"disturbance.vibratory.frequencies" = { uniform = [0.5, 10.0] }

[variants]
PD = { "observer.form" = "off" }
PD-DOB = {}
"""


def sweep_file_text(tuned: dict[str, dict]) -> str:
    """:data:`SWEEP_FILE`'s text: PD, PD-DOB, then each tuned law."""
    lines = [SWEEP_HEADER.rstrip("\n")]
    for label, keys in tuned.items():
        values = law_values(KINDS[label], keys)
        inner = ", ".join(f"{json.dumps(key)} = {_toml_value(v)}" for key, v in values.items())
        lines.append(f"{label} = {{ {inner} }}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the study's table; ``--write`` also writes the shipped files."""
    parser = argparse.ArgumentParser(
        prog="python -m mobman_pin.studies.law_tuning", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--write", action="store_true", help=f"write {TUNED_FILE.name} and {SWEEP_FILE.name}")
    args = parser.parse_args(argv)
    try:
        study = law_tuning()
    except KeyboardInterrupt:
        print("law tuning: interrupted; nothing written", file=sys.stderr)
        return 130
    except MobmanError as exc:
        print(f"law tuning: {exc}", file=sys.stderr)
        return 2
    print("\n".join(law_tuning_table(study)))
    if args.write:
        text = tuned_file_text(study)
        atomic_write(TUNED_FILE, lambda h: h.write(text), binary=False)
        sweep = sweep_file_text({label: law["values"] for label, law in study["laws"].items()})
        atomic_write(SWEEP_FILE, lambda h: h.write(sweep), binary=False)
        print(f"written: {TUNED_FILE}, {SWEEP_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
