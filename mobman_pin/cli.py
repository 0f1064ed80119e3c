"""The ``mobman`` command line.

Exit codes: 0 on success, 2 on a user error (one line on stderr, no
traceback; ``--debug`` shows it), 1 on an internal failure, 130 on Ctrl-C
(SIGINT) and 143 on SIGTERM, each after what was computed is saved. Output
folders are checked for writing before anything runs, and held by one
command at a time (:mod:`mobman_pin.common.locks`).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .common.budget import BUDGET_ENV, budget_rule
from .common.interrupts import deferred, exit_status, handle_signals, signal_name
from .common.locks import locked
from .control.laws.tuned import GPI_ORDER, LABELS
from .exceptions import MobmanError, SimulationError
from .model import paper
from .model.kinematics import configuration
from .mujoco.model import MUJOCO_INSTALL
from .results.metrics import NO_OUTPUTS
from .results.result import check_writable
from .sim.engine import BACKENDS, loop_status
from .version import __version__

#: On MuJoCo the shipped scenarios' starts ask more of the wheels than they can pass to the ground.
MUJOCO_NOTE = (
    "--set plant.kind=mujoco chooses the plant: pinocchio (the rolling-constraint model, default) or mujoco\n"
    f"({MUJOCO_INSTALL}; keys plant.ground_friction, plant.timestep, plant.patch).\n"
    "On MuJoCo the shipped scenarios' starts exceed the wheels' traction and diverge within\n"
    "milliseconds; the slip study starts on its circle (mobman sweep mujoco_slip, docs/guide/mujoco.md)."
)

#: What a divergence on MuJoCo from the scenario's own start adds to its line.
WARM_START_HINT = (
    "on MuJoCo a start from rest far from the reference asks more traction than the wheels have: "
    "--set initial.warm_start=10 starts from the rolling plant's state at t = 10 s (docs/guide/mujoco.md)"
)

#: The variants ``mobman compare --variant NAME`` knows by name alone: the
#: keys each sets on every scenario (after --set). "PD-DOB" is the scenario as
#: it is; each tuned law (mobman_pin/tuned_laws.toml, by its table's label)
#: runs alone with its tuned gains.
NAMED_VARIANTS: dict[str, tuple[str, ...]] = {
    "PD": ("observer.form=off",),
    "PD-DOB": (),
    **{
        label: (f"controller.law={kind}", "observer.form=off", "controller.gains=tuned")
        + ((f"controller.order={GPI_ORDER}",) if label != kind else ())
        for label, kind in LABELS.items()
    },
}

EPILOG = {
    "reproduce": "example:\n  mobman reproduce --out results\n  mobman reproduce --out quick --set duration=12\n"
    "  mobman reproduce --out results --no-mujoco   (without the MuJoCo section)\n"
    "  mobman reproduce --out results --workers 1   (every run in this process, one after another)\n\n" + MUJOCO_NOTE,
    "simulate": "example:\n  mobman simulate my_run.toml --out runs --set observer.form=literal\n"
    "  mobman simulate paper_impact --set controller.allocation=qp --set 'actuators.limits=[4, 4, 4, 4]'\n\n"
    + MUJOCO_NOTE,
    "compare": "example:\n  mobman compare a.toml b.toml --set duration=15\n"
    "  mobman compare paper_impact paper_vibratory\n"
    "  mobman compare paper_impact --variant PD --variant PD-DOB --variant 'ADRC: controller.law=adrc "
    "observer.form=off'\n"
    "  mobman compare physical_impact --variant PD-DOB --variant adrc --variant gpi   (the laws' tuned gains)\n\n"
    "With --variant every scenario runs once per variant, each run a row (and, with --out, files\n"
    "SCENARIO_VARIANT.*): 'NAME: key=value ...' sets the keys after --set (a value with spaces\n"
    "quoted: 'X: \"actuators.limits=[4, 4, 4, 4]\"'); a name alone is one of\n"
    f"{', '.join(NAMED_VARIANTS)}:\n"
    "PD without the observer, PD-DOB the scenario as it is, a law's name that law alone with its\n"
    "tuned gains (controller.gains=tuned; gpi is adrc of order 2).\n\n" + MUJOCO_NOTE,
    "info": "example:\n  mobman info\n  mobman info --urdf tiago\n  mobman info --urdf tiago --arm arm_1_joint "
    "arm_2_joint arm_3_joint --end-effector arm_tool_link",
    "animate": "example:\n  mobman animate --scenario paper_impact --html impact.html\n"
    "  mobman animate --result results/runs/impact_pd_dob.npz\n"
    "  mobman animate --scenario tiago_circle --html tiago.html\n\n" + MUJOCO_NOTE,
    "sweep": "example:\n  mobman sweep paper_robustness --out robustness\n"
    "  mobman sweep paper_robustness --out small --samples 20\n"
    "  mobman sweep mujoco_slip --out slip --samples 2   (on MuJoCo: ground friction and payload)\n"
    "  mobman sweep my_sweep.toml --out runs/sweep --scheduler tcp://127.0.0.1:8786\n\n" + MUJOCO_NOTE,
    "scenarios": "example:\n  mobman scenarios\n  mobman simulate paper_impact   (a name it lists)",
    "sweep-report": "example:\n  mobman sweep-report robustness --tolerance 0.005",
}


def _progress_factory(quiet: bool):
    """Returns label -> callback(t) drawing a tqdm bar on a terminal (with
    tqdm installed); None when quiet or when there is nothing to show."""
    if quiet or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None

    def factory(label: str, total: float):
        # delay: only runs longer than about a second of wall time show a bar
        bar = tqdm(
            total=total,
            desc=label,
            unit="s",
            leave=False,
            delay=1.0,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]",
        )
        done = [False]

        def update(t: float):
            bar.update(t - bar.n)
            if t >= total - 1e-9 and not done[0]:  # a loop may report its last time twice
                done[0] = True
                bar.close()

        return update

    return factory


def cmd_reproduce(args) -> int:
    from .studies.pool import Progress
    from .studies.reproduce import reproduce, results_table
    from .sweep.runner import worker_count

    workers, capped = worker_count(args.workers)
    if capped:
        print(f"mobman: {capped}", file=sys.stderr)
    check_writable(args.out)
    with locked(args.out, "mobman reproduce"):
        summary = reproduce(
            args.out,
            args.set,
            progress=None if args.quiet else Progress(Path(args.out), workers),
            html=not args.no_html,
            tuning=not args.no_tuning,
            mujoco=not args.no_mujoco,
            workers=workers,
        )
    print(results_table(summary))
    size = sum(f.stat().st_size for f in Path(args.out).rglob("*") if f.is_file())
    print(f"\nfigures, tables and runs written to {Path(args.out).resolve()} ({size / 1e6:.0f} MB)")
    return 0


def save_partial(result, folder, stem: str, say: bool = True) -> Path:
    """Write a partial result; say so (if ``say``) only once it is on disk.
    Returns the path of its ``.npz``."""
    from .scenario.experiment import save_run

    with deferred():
        paths = save_run(result, folder, stem + "_partial")
    if say:
        print(f"mobman: run {result.message}; partial result saved to {paths['npz']}", file=sys.stderr)
    return paths["npz"]


def cmd_simulate(args) -> int:
    from .scenario.files import load_scenario, scenario_path

    scenario = load_scenario(scenario_path(args.scenario), args.set)
    check_writable(args.out)
    with locked(args.out, "mobman simulate"):  # one writer per folder, for the whole run
        return _simulate(args, scenario)


def _simulate(args, scenario) -> int:
    """``mobman simulate``'s run and its files, once its --out is held."""
    from .scenario.experiment import run, save_run

    factory = _progress_factory(args.quiet)
    stem = scenario.name
    try:
        result = run(
            scenario, progress=factory(stem, scenario.timing.duration) if factory else None, backend=args.backend
        )
    except SimulationError as exc:
        if exc.result is None:
            raise
        saved = save_partial(exc.result, args.out, stem, say=False)  # the error's one line says it
        hint = ""
        if scenario.plant.mujoco and not scenario.initial.warm_start:
            hint = f"; {WARM_START_HINT}"
        raise SimulationError(
            f"{exc}; partial result saved to {saved}{hint}", exc.time, exc.quantity, exc.result
        ) from exc
    if result.partial:
        save_partial(result, args.out, stem)
        return exit_status()
    with deferred():
        paths = save_run(result, args.out, stem)
    _print_metrics(stem, result)
    _print_status(stem, result)
    _print_backend(args, stem, result)
    print(f"written: {', '.join(str(p) for p in paths.values())}")
    return 0


def has_height(result) -> bool:
    """Whether a run's task has a z output to measure e_z on: y2 has a z
    row (an arm of three joints or more, or a pose) and the desired end
    effector a finite height. The planar arm's e_z is zero by construction:
    not printed."""
    y, ee_des = np.asarray(result.y), np.asarray(result.ee_des)
    return y.ndim == 2 and y.shape[1] >= 5 and bool(np.isfinite(ee_des[:, 2]).all())


def _errors(m: dict, height: bool) -> str:
    """The summary's errors [mm] from a run's metrics dict, or the metrics'
    note where the policy gave no outputs."""
    if m.get("note") == NO_OUTPUTS:
        return NO_OUTPUTS
    ez = m.get("max_abs_ez")
    z = f", max |e_z| = {1e3 * ez:.3f} mm" if height and ez is not None and np.isfinite(ez) else ""
    return (
        f"max |e_x| = {1e3 * m['max_abs_ex']:.3f} mm, max |e_y| = {1e3 * m['max_abs_ey']:.3f} mm"
        + z
        + f", RMS |(e_x, e_y)| = {1e3 * m['rms_norm']:.3f} mm"
    )


def controller_label(controller: dict, short: bool = False) -> str:
    """A run's controller from its resolved ``[controller]`` table: the
    law and its allocation ("pd", "pid with qp"), and for a law which gains
    ran ("adrc, gains: tuned (tuned_laws.toml)"; ``short``: "adrc, tuned
    gains", nothing for the defaults)."""
    from .control.laws.registry import LAW_KEYS
    from .control.laws.tuned import gains_note

    law = controller.get("law", "pd")
    allocation = controller.get("allocation", "decoupling")
    name = law if allocation == "decoupling" else f"{law} with {allocation}"
    gains = controller.get("gains", "default")
    if short:
        return f"{name}, tuned gains" if gains == "tuned" else name
    given = {key: controller[key] for key in LAW_KEYS if key in controller}
    note = gains_note(law, gains, given)
    return f"{name}, gains: {note}" if note else name


def _print_metrics(name, result):
    m = result.metadata["metrics"]
    kind = controller_label(result.metadata.get("scenario", {}).get("controller", {}))
    saturated = m.get("qp_saturated_share")
    at_bound = "" if saturated is None else f", the QP at a bound {100 * saturated:.2f} % of the samples"
    warm = result.metadata.get("warm_start")
    after = f" after the warm start at {warm['t0']:g} s" if warm else ""
    print(
        f"{name} ({kind}): {_errors(m, has_height(result))}, torque noise {m['torque_noise']:.3f} N m "
        f"(t >= {m['window_start']:g} s{after}){at_bound}; wall time {result.metadata['wall_time_s']:.2f} s"
    )


def _print_status(name, result) -> None:
    """How the run ended, in one line: "completed" in health, or "degraded" and every limit it is beyond
    (docs/design.md, section 21)."""
    status, reason = result.verdict()
    print(
        f"{name}: {status}" + (f": {reason}" if reason else " (in health: torques, joint speeds, traction, supports)")
    )


def _print_backend(args, name, result) -> None:
    """With --verbose: which loop ran a run and why, in one line."""
    if args.verbose:
        print(f"{name}: {result.backend_reason}")


def parse_variant(text: str) -> tuple[str, tuple[str, ...]]:
    """A ``--variant``: ``NAME`` (one of :data:`NAMED_VARIANTS`) or ``NAME:
    key=value ...`` (the keys split as a shell splits words: quote a value
    with spaces, ``'X: "actuators.limits=[4, 4, 4, 4]"'``).

    Returns:
        (the name, its key=value overrides).

    Raises:
        MobmanError: No name, a name that cannot name a file, a name alone
            that is not a named variant, or a word without ``=``.
    """
    from .common.validation import file_name

    name, colon, rest = text.partition(":")
    name = name.strip()
    try:
        file_name("its name", name, max_length=60)
    except MobmanError as exc:
        raise MobmanError(f"--variant {text!r:.80}: {exc} (write NAME or 'NAME: key=value ...')") from None
    if not colon:
        if name not in NAMED_VARIANTS:
            from .common.validation import suggest

            raise MobmanError(
                f"--variant {name!r}: no variant of that name{suggest(name, NAMED_VARIANTS)}; a name alone is one "
                f"of {', '.join(NAMED_VARIANTS)}; give others their keys: '{name}: key=value ...'"
            )
        return name, NAMED_VARIANTS[name]
    try:
        words = tuple(shlex.split(rest))
    except ValueError as exc:
        raise MobmanError(f"--variant {text!r:.80}: {exc}") from None
    if not words:
        raise MobmanError(f"--variant {text!r:.80}: no key=value after {name + ':'!r}")
    for word in words:
        if "=" not in word:
            raise MobmanError(f"--variant {text!r:.80}: {word!r} is not key=value")
    return name, words


def cmd_compare(args) -> int:
    from .scenario.files import load_scenario, scenario_path

    variants = [parse_variant(text) for text in args.variant]
    names = [name for name, _ in variants]
    twice = next((name for name in names if names.count(name) > 1), None)
    if twice is not None:
        raise MobmanError(f"--variant {twice!r} is given twice: each variant names its row (and its files in --out)")
    runs = []  # (label, variant name, scenario): all validated first
    for path in args.scenarios:
        for name, keys in variants or [("", ())]:
            try:
                scenario = load_scenario(scenario_path(path), [*args.set, *keys])
            except MobmanError as exc:
                if not name:
                    raise
                raise MobmanError(f"variant {name!r}: {exc}") from None
            runs.append((f"{path}, variant {name}" if name else path, name, scenario))
    _check_distinct_runs(runs, args.set)
    args.on_stop = (
        f"the runs completed before it are saved in {args.out}"
        if args.out
        else "nothing is saved (give --out to keep the runs)"
    )
    if not args.out:
        return _compare(args, runs, bool(variants))
    _check_distinct_names([label for label, _, _ in runs], [_stem(s, name) for _, name, s in runs])
    check_writable(args.out)
    with locked(args.out, "mobman compare"):
        return _compare(args, runs, bool(variants))


def _check_distinct_runs(runs, overrides: list[str]) -> None:
    """Two of compare's runs that would compute the same (the same settings,
    an observer that does not run counted as off) are refused, naming both:
    their rows would be one controller under two names.

    Raises:
        MobmanError: Two such runs.
    """
    from .scenario.files import first_same, same_runs_tail

    same = first_same([scenario for _, _, scenario in runs])
    if same is not None:
        first, label = (runs[i][0] for i in same)
        raise MobmanError(
            f"{first} and {label} run the same scenario{' (given twice)' if first == label else ''}"
            + same_runs_tail(overrides)
        )


def _compare(args, runs, variants: bool) -> int:
    """``mobman compare``'s runs and table (and files, once its --out is held)."""
    from .results.tables import markdown_table
    from .scenario.experiment import run, save_run

    factory = _progress_factory(args.quiet)
    header = ["scenario", *(["variant"] if variants else []), "controller", "observer"]
    header += ["max abs e_x [mm]", "max abs e_y [mm]", "RMS abs e [mm]", "wall time [s]", "status"]
    rows: list[list[str]] = []
    reasons: list[str] = []

    def print_table() -> None:  # the rows so far, each degraded run's reason below them
        print("\n".join(markdown_table(header, rows) + ([""] + [f"degraded: {r}" for r in reasons] if reasons else [])))

    for _, name, scenario in runs:
        stem = _stem(scenario, name)
        result = run(
            scenario,
            progress=factory(stem, scenario.timing.duration) if factory else None,
            backend=args.backend,
        )
        if result.partial:
            if args.out:
                save_partial(result, args.out, stem)
            print_table()
            kept = f"{stem}'s partial run and the runs before it are in {args.out}" if args.out else "nothing is saved"
            print(
                f"mobman: stopped by {signal_name()} during {stem}: the table holds the {len(rows)} of {len(runs)} "
                f"runs completed before it; {kept}",
                file=sys.stderr,
            )
            return exit_status()
        if args.out:
            with deferred():
                save_run(result, args.out, stem)
        _print_backend(args, stem, result)
        m = result.metadata["metrics"]
        controller = controller_label(result.metadata["scenario"]["controller"], short=True)
        observer = scenario.observer.form if scenario.observer_on else "off"  # a law runs without the observer
        cells = [scenario.name, *([name] if variants else []), controller, observer]
        if m.get("note") == NO_OUTPUTS:
            cells += [NO_OUTPUTS, "", ""]
        else:
            cells += [f"{1e3 * m['max_abs_ex']:.3f}", f"{1e3 * m['max_abs_ey']:.3f}", f"{1e3 * m['rms_norm']:.3f}"]
        rows.append([*cells, f"{result.metadata['wall_time_s']:.1f}", result.status])
        if result.status_reason:
            reasons.append(f"{stem}: {result.status_reason}")
    print_table()
    return 0


def _stem(scenario, variant: str) -> str:
    """The files' name of a compared run: the scenario's, with its variant's."""
    return f"{scenario.name}_{variant}" if variant else scenario.name


def _check_distinct_names(paths, stems) -> None:
    """Runs saved into one folder need names of their own: each names its
    files there (the scenario's name, with a variant's).

    Raises:
        MobmanError: Two runs share a name (both named).
    """
    first: dict[str, object] = {}
    for path, stem in zip(paths, stems):
        if stem in first:
            raise MobmanError(
                f"{first[stem]} and {path} are both named {stem!r}: their files in --out would "
                "overwrite each other; give one another name (name = ... in the file, or run them apart)"
            )
        first[stem] = path


def cmd_info(args) -> int:
    from .scenario.files import load_scenario, scenario_path
    from .scenario.records import RobotSpec

    # a named robot's joints default to those of its shipped scenario
    named = {"tiago": load_scenario(scenario_path("tiago_circle")).robot} if args.urdf == "tiago" else {}
    default = named.get(args.urdf, RobotSpec())
    spec = RobotSpec(
        urdf=args.urdf or "",
        wheels=tuple(args.wheels or default.wheels),
        arm=tuple(args.arm or default.arm),
        end_effector=args.end_effector or default.end_effector,
        locked=default.locked if args.urdf in named else (),
    )
    robot = spec.load()
    arm0 = (list(paper.INITIAL_ARM) + [0.0] * robot.k)[: len(robot.arm_joints)]
    q = configuration(robot, *paper.INITIAL_BASE, list(paper.INITIAL_WHEELS) + arm0)
    eta = np.zeros(robot.k)
    rd = robot.reduced_dynamics(q, eta)
    np.set_printoptions(precision=INFO_DIGITS, suppress=True, linewidth=120)
    print(robot)
    print(f"source: {robot.source.path}")
    print(f"loop: {loop_status()}")
    print(f"eta order: {', '.join(robot.joint_names)}")
    print(f"state: (x, y, phi) = {shown(paper.INITIAL_BASE)}, arm joints = {shown(arm0)}, at rest")
    print("S (Pinocchio velocity = S eta; rows vx, vy, omega, then joints in Pinocchio order):")
    print(shown(robot.S))
    print("M~ = S^T M S [SI]:")
    print(shown(rd.M))
    print("C~ = S^T (C + M Sdot eta) [N m]:", shown(rd.C))
    print("E~ =", "identity" if np.array_equal(rd.E, np.eye(robot.k)) else shown(rd.E))
    return 0


#: Decimals ``mobman info`` prints.
INFO_DIGITS = 6


def shown(values) -> np.ndarray:
    """An array as ``mobman info`` prints it: rounded to INFO_DIGITS
    decimals, a negative zero (-0.0, or a negative number that rounds to
    zero) as 0 (NumPy would print "-0.")."""
    return np.round(np.asarray(values, dtype=float), INFO_DIGITS) + 0.0


def cmd_animate(args) -> int:
    """Simulate or load a run, then record it to HTML or serve it live."""
    from .results.result import SimulationResult
    from .scenario.experiment import run
    from .scenario.files import load_scenario, scenario_path, stored_scenario
    from .viewer import LiveViewer, Scene, save_scene
    from .viewer.scene import undrawn_note

    if args.urdf and not args.result:
        raise MobmanError("--urdf goes with --result (a scenario names its own robot; use --set robot.urdf=...)")
    if args.html:
        check_writable(Path(args.html).resolve().parent)
    if args.result:
        result = SimulationResult.load(args.result)
        scenario = stored_scenario(result.metadata.get("scenario"), args.result, args.urdf)
    else:
        scenario = load_scenario(scenario_path(args.scenario), args.set)
        result = run(scenario)
        if result.partial:
            return exit_status()
    robot = scenario.robot.load()
    scene = Scene(robot, result, fps=args.fps, speed=args.speed, source=args.result or scenario.name)
    if scene.undrawn:
        print(f"mobman: note: {undrawn_note(scene.undrawn)}", file=sys.stderr)
    if args.html:
        with deferred():
            out = save_scene(scene, args.html)
        print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, {len(result.t)} samples)")
        return 0
    with LiveViewer(args.port) as live:
        live.send_scene(scene)
        print(f"Meshcat: open {live.web_url} (serving on loopback; Ctrl-C to stop)", flush=True)
        if args.no_browser_wait:
            return 0
        while live.process.poll() is None:  # an interrupt leaves the with block: the server stops
            time.sleep(0.5)
    return 0


def _run_bar(quiet: bool, label: str):
    """(done, total) -> a tqdm bar over runs, or None."""
    if quiet or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    state: dict[str, Any] = {}

    def update(done: int, total: int):
        bar = state.setdefault("bar", tqdm(total=total, initial=done, desc=label, unit="run", leave=False))
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return update


def cmd_sweep(args) -> int:
    from .sweep import SWEEP_DIR, load_sweep, run, worker_count
    from .sweep.report import counted, report

    source = Path(args.sweep)
    path = source if source.suffix == ".toml" or source.exists() else SWEEP_DIR / f"{args.sweep}.toml"
    if not path.exists() and path.parent == SWEEP_DIR:
        from .common.validation import suggest

        shipped = sorted(p.stem for p in SWEEP_DIR.glob("*.toml"))
        raise MobmanError(
            f"no shipped sweep {args.sweep!r}{suggest(args.sweep, shipped)}; shipped: {', '.join(shipped)}"
        )
    _check_scenario_keys(args.set)
    sweep = _sized(load_sweep(path, args.set), args.samples, args.seed)  # validated whole before anything runs
    check_writable(args.out)
    client, workers = None, args.workers
    if args.scheduler:
        try:
            from dask.distributed import Client

            client = Client(args.scheduler, timeout=args.connect_timeout)
        except ImportError as exc:
            raise MobmanError(f"sweeps need Dask: pip install 'mobman_pin[sweep]' ({exc})") from None
        except (OSError, TimeoutError) as exc:
            raise MobmanError(f"cannot reach the Dask scheduler at {args.scheduler}: {exc}") from None
        except Exception as exc:  # Dask's comm layers raise many kinds for an address they cannot use
            raise MobmanError(
                f"cannot connect to the Dask scheduler at {args.scheduler}: {type(exc).__name__}: {exc}"
            ) from None
    elif workers != 0:
        workers, capped = worker_count(workers)
        if capped:
            print(f"mobman: note: {capped}", file=sys.stderr)
    try:
        with locked(args.out, "mobman sweep"):  # the sweep and its report, one process at a time
            summary = run(
                sweep, client=client, out=args.out, workers=workers, progress=_run_bar(args.quiet, sweep.name)
            )
            print(
                f"{sweep.name}: {counted(summary['computed'], 'run')} computed, {summary['skipped']} already done, "
                f"{summary['total']} in all ({summary['wall_time_s']:.1f} s)"
            )
            result = report(args.out, worst_runs=not args.no_worst)
    finally:
        if client is not None:
            client.close()
    print(result["table"])
    print(f"\nrows, report and figures in {Path(args.out).resolve()}")
    return 0


def _check_scenario_keys(overrides: list[str]) -> None:
    """``--set`` sets keys of the sweep's base scenario; a sweep file's own
    key there is a mistake worth naming (its options are --samples, --seed)."""
    from .sweep.spec import SWEEP_KEYS

    for item in overrides:
        key = item.partition("=")[0].strip()
        if key in SWEEP_KEYS and key not in ("name", "description"):  # those two are a scenario's too
            options = {"samples": "--samples N", "seed": "--seed N"}
            hint = f"use {options[key]}" if key in options else "change it in the sweep file"
            raise MobmanError(f"--set {item}: {key!r} is a key of the sweep file, not of its scenario; {hint}")


def _sized(sweep, samples: int | None, seed: int | None):
    """The sweep with ``--samples`` and ``--seed`` in place of its file's
    (checked again as the file's are: a grid sweep has no sample count)."""
    import dataclasses

    if samples is not None and sweep.grid:
        raise MobmanError(
            f"--samples {samples}: sweep {sweep.name!r} runs a [grid] ({sweep.n_samples} points), not random samples"
        )
    changes = {k: v for k, v in (("samples", samples), ("seed", seed)) if v is not None}
    return dataclasses.replace(sweep, **changes) if changes else sweep


def cmd_scenarios(args) -> int:
    """List the shipped scenarios and sweeps, each with its description."""
    from .scenario.files import SCENARIO_DIR, load_scenario
    from .sweep import SWEEP_DIR, load_sweep

    print("scenarios (mobman simulate NAME, mobman animate --scenario NAME):")
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        print(f"  {path.stem:<20} {load_scenario(path).description}")
    print("sweeps (mobman sweep NAME):")
    for path in sorted(SWEEP_DIR.glob("*.toml")):
        sweep = load_sweep(path)
        print(f"  {path.stem:<20} {sweep.description} ({sweep.n_runs} runs)")
    return 0


def cmd_sweep_report(args) -> int:
    from .sweep.report import report

    result = report(args.folder, args.tolerance, worst_runs=not args.no_worst)
    print(result["table"])
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage mistakes end as every user error does: one line, exit status 2."""

    def error(self, message: str):
        self.exit(2, f"mobman: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mobman",
        description="Robust decoupling control of wheeled mobile manipulators on Pinocchio "
        "(reduced nonholonomic dynamics, PD + disturbance observer).",
        epilog="examples:\n  mobman reproduce --out results\n  mobman simulate scenario.toml --out runs\n"
        "  mobman animate --scenario paper_impact --html impact.html\n"
        "  mobman sweep paper_robustness --out robustness",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"mobman_pin {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, help_text):
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text,
            epilog=EPILOG[name],
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
        return p

    def add_set(p):
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a scenario key, e.g. observer.form=literal (repeatable)",
        )

    def add_record_every(p):
        p.add_argument(
            "--record-every",
            action=_RecordEvery,
            metavar="N",
            help="keep every Nth sample (the scenario key record_every; metrics use every sample)",
        )

    def add_backend(p):
        p.add_argument(
            "--backend",
            choices=BACKENDS,
            default="auto",
            help="the compiled core where it covers the run (auto, the default), or python, or compiled",
        )
        p.add_argument("--verbose", action="store_true", help="also print which loop ran each run and why")

    p = add(
        "reproduce",
        "run the paper's section 5 (PD and PD-DOB under vibratory and impact disturbances), "
        "the same on a physical robot, the observer tuning study and the slip study on MuJoCo",
    )
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument(
        "--no-html", action="store_true", help="do not write the Meshcat HTML recordings (impact PD-DOB, TIAGo)"
    )
    p.add_argument("--no-tuning", action="store_true", help="skip the observer tuning study (15 runs)")
    p.add_argument(
        "--no-mujoco",
        action="store_true",
        help="skip the MuJoCo section (the slip study, 36 runs, and TIAGo on both plants)",
    )
    p.add_argument(
        "--workers",
        type=lambda text: _count(text, 1),
        default=None,
        metavar="N",
        help="runs computed at a time, each in a worker process of this machine (default: one per core, as "
        "many as the memory budget holds); 1: every run in this process, one after another",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_set(p)
    p.set_defaults(func=cmd_reproduce)

    p = add("simulate", "run one scenario file and save its result, CSV and JSON summary")
    p.add_argument("scenario", help="scenario TOML file, or the name of a shipped one (paper_impact)")
    p.add_argument("--out", default="runs", help="output folder (default: runs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_set(p)
    add_record_every(p)
    add_backend(p)
    p.set_defaults(func=cmd_simulate)

    p = add("compare", "run several scenario files, or variants of them, and print one table")
    p.add_argument("scenarios", nargs="+", help="scenario TOML files, or names of shipped ones")
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="'NAME[: KEY=VALUE ...]'",
        help="run each scenario as this variant (repeatable): NAME: key=value ..., or a name alone "
        f"({', '.join(NAMED_VARIANTS)})",
    )
    p.add_argument("--out", default=None, help="also save each run into this folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_set(p)
    add_record_every(p)
    add_backend(p)
    p.set_defaults(func=cmd_compare)

    p = add("info", "print the reduced model of a robot at the paper's initial state")
    p.add_argument(
        "--urdf",
        default=None,
        help="URDF file, or tiago (its joints from the shipped tiago_circle scenario); "
        "default: the shipped paper robot",
    )
    p.add_argument("--wheels", nargs=2, metavar=("RIGHT", "LEFT"), help="wheel joint names")
    p.add_argument("--arm", nargs="+", help="arm joint names, base outwards")
    p.add_argument("--end-effector", help="end-effector frame name")
    p.set_defaults(func=cmd_info)

    p = add("animate", "play a run in Meshcat in the browser, or record it to one HTML file")
    source = p.add_mutually_exclusive_group()
    source.add_argument(
        "--scenario", default="paper_impact", help="scenario file, or the name of a shipped one (default: paper_impact)"
    )
    source.add_argument("--result", help="a saved result (.npz) to play instead of simulating")
    p.add_argument(
        "--urdf",
        default=None,
        help="with --result: the robot's URDF, instead of the one the result names (a result may name "
        "only a URDF beside it, in the package's data or in MOBMAN_PIN_ROOTS)",
    )
    add_set(p)
    add_record_every(p)
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default 1.0)")
    p.add_argument("--fps", type=float, default=30.0, help="keyframes per second of the recording (default 30)")
    p.add_argument("--html", default=None, help="write a self-contained HTML recording here and exit")
    p.add_argument(
        "--port", type=_port, default=None, help="Meshcat server port on 127.0.0.1 (default: first free from 7000)"
    )
    p.add_argument(
        "--no-browser-wait",
        action="store_true",
        help="send the scene to the server and exit (for scripted checks) instead of serving",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate, on_stop="nothing is saved (animate writes its recording of a whole run only)")

    p = add("sweep", "run (or resume) a robustness sweep on Dask and write its table and report")
    p.add_argument("sweep", help="sweep TOML file, or the name of a shipped one (paper_robustness)")
    p.add_argument(
        "--out", default="sweep", help="output folder; a rerun into it computes only missing runs (default: sweep)"
    )
    p.add_argument(
        "--samples",
        type=lambda text: _count(text, 1),
        default=None,
        help="random samples to draw (default: the sweep file's)",
    )
    p.add_argument("--seed", type=_count, default=None, help="the samples' seed (default: the sweep file's)")
    p.add_argument(
        "--scheduler",
        type=_scheduler,
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler (tcp://HOST:PORT); default: a LocalCluster on loopback. "
        "A scheduler runs pickled code on its workers and sends pickled results back: connect only "
        "to a scheduler you trust (it is trusted by design)",
    )
    p.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="LocalCluster worker processes (default: one per core; at most one per core and as many "
        "as the memory budget holds; 0: serial, without Dask)",
    )
    p.add_argument("--connect-timeout", type=float, default=10.0, help=argparse.SUPPRESS)
    p.add_argument("--no-worst", action="store_true", help="do not re-simulate the worst run of each variant")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_set(p)
    p.set_defaults(func=cmd_sweep)

    p = add("scenarios", "list the shipped scenarios and sweeps, with their descriptions")
    p.set_defaults(func=cmd_scenarios, on_stop="nothing to save")

    p = add("sweep-report", "write the report of a sweep folder: statistics per variant, CDF, worst runs")
    p.add_argument("folder", help="the sweep's --out folder")
    p.add_argument(
        "--tolerance",
        type=_tolerance,
        default=None,
        help="max error counted as within tolerance [m] (default: the sweep's)",
    )
    p.add_argument("--no-worst", action="store_true", help="do not re-simulate the worst run of each variant")
    p.set_defaults(func=cmd_sweep_report)
    return parser


class _RecordEvery(argparse.Action):
    """``--record-every N`` is the override ``--set record_every=N`` (the scenario validates it)."""

    def __call__(self, parser, namespace, value, option_string=None):
        namespace.set = [*namespace.set, f"record_every={value}"]


def _count(text: str, least: int = 0) -> int:
    """A whole number >= ``least`` given on the command line (a seed; a sample count, >= 1)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{value}: expected a whole number >= {least}")
    return value


def _workers(text: str) -> int:
    try:
        workers = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of workers") from None
    if not 0 <= workers <= 256:
        raise argparse.ArgumentTypeError(f"{workers} workers: expected 0 (serial) to 256")
    return workers


#: URL schemes of a remote Dask scheduler's address that need no more
#: configuration than the address (tls:// needs Dask's security settings and
#: ucx:// the UCX package: connect to those from Python with a Client).
SCHEDULER_SCHEMES = ("tcp", "ws")


def _scheduler(text: str) -> str:
    """A scheduler's address, SCHEME://HOST:PORT, checked before Dask sees it."""
    from urllib.parse import urlsplit

    form = f"expected tcp://HOST:PORT (schemes: {', '.join(SCHEDULER_SCHEMES)})"
    try:
        parts = urlsplit(text)
        host = parts.hostname
    except ValueError as exc:  # an unclosed [IPv6 bracket
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}; {form}") from None
    try:
        port = parts.port
    except ValueError:
        port = -1
    if not parts.scheme or "://" not in text:
        raise argparse.ArgumentTypeError(f"{text!r}: {form}")
    if parts.scheme not in SCHEDULER_SCHEMES:
        raise argparse.ArgumentTypeError(f"{text!r}: scheme {parts.scheme!r} is not a Dask scheduler's; {form}")
    if not host:
        raise argparse.ArgumentTypeError(f"{text!r}: no host; {form}")
    if port is None:
        raise argparse.ArgumentTypeError(f"{text!r}: no port; {form}")
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: the port is not a port number (1-65535); {form}")
    if parts.path not in ("", "/") or parts.query or parts.fragment:
        raise argparse.ArgumentTypeError(f"{text!r}: a path or query after the port; {form}")
    return text


def _tolerance(text: str) -> float:
    """A tolerance [m], checked as a sweep file's (:func:`~mobman_pin.sweep.spec.check_tolerance`)."""
    from .sweep.spec import check_tolerance

    try:
        return check_tolerance(float(text))
    except (ValueError, MobmanError):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of metres") from None


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (1-65535)")
    return port


def _out_of_memory(argv: list[str]) -> str:
    """The message for a MemoryError: which command, and how the budget works."""
    return (
        f"mobman {shlex.join(argv)} ran out of memory. Requests whose size comes from a file or a value you gave "
        f"are estimated first and refused above the memory budget ({budget_rule()}); this one was not, or the "
        f"memory went to other processes: set {BUDGET_ENV} lower, or make the run smaller"
    )


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr ("mobman: warning: ..."), not Python's
    file and line: a deprecated key is the user's to change, not a bug."""
    print(f"mobman: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug
    try:
        with handle_signals(), warnings.catch_warnings():
            warnings.simplefilter("once", FutureWarning)  # a deprecated key's line once, not once per run
            warnings.showwarning = _show_warning
            return args.func(args)
    except KeyboardInterrupt as interrupt:
        saved = getattr(args, "on_stop", "every result computed before it is saved")
        print(f"mobman: stopped by {signal_name(interrupt)}; {saved}", file=sys.stderr)
        return exit_status(interrupt)
    except BrokenPipeError:  # output piped into head and closed: not an error
        sys.stdout = open(os.devnull, "w")
        return 0
    except MobmanError as exc:
        if debug:
            traceback.print_exc()
        print(f"mobman: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        if debug:
            traceback.print_exc()
        print(f"mobman: error: {_out_of_memory(sys.argv[1:] if argv is None else argv)}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: say so, with the traceback on request
        if debug:
            traceback.print_exc()
        print(
            f"mobman: internal error ({type(exc).__name__}: {exc}); rerun with --debug and report it", file=sys.stderr
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
