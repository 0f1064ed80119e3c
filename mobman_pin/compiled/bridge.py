"""The compiled core: the whole closed loop in C++ on Pinocchio (``mobman_pin._core``).

``pip install .`` builds the extension ``mobman_pin._core`` from ``cpp/``
(CMakeLists.txt, scikit-build-core, nanobind) where a C++ compiler is present,
and installs the pure-Python package where the build fails; ``pip install -e
'.[test]'`` does the same for an editable install, whose import redirect
serves the modules from the checkout and ``_core`` from the environment. This
module imports the extension from the package (nowhere else) and translates
the Python objects of a run for it;
:mod:`mobman_pin.sim.engine` decides which loop runs and
:mod:`mobman_pin.compiled.loop` drives a compiled run. The Python loop stays the readable reference: the core implements
the same algorithms in the same order, and the tests compare both on every
shipped scenario.

The C++ model is rebuilt here from the Python model's joints, placements,
inertias, gravity and armature, so the Pinocchio whose headers the core was
compiled with need not be the one that runs.

In a source checkout (an editable install) the core must have been built
from the sources ``cpp/`` holds now: its ``SOURCE_DIGEST`` is compared with
the digest of ``cpp/*.hpp`` and ``cpp/*.cpp``, and a core built from other
sources is not used ("built from other sources than cpp/ holds now").

``MOBMAN_PIN_CORE=off`` in the environment makes the core count as not built
(the whole package then runs on the Python path, as on a machine without a
compiler).

A core that is built but not where the imported package is, is said so:
``python -m mobman_pin`` from the root of a checkout after ``pip install .``
imports the checkout (the current folder comes first on ``sys.path``), whose
folder has no ``_core``; the installed package beside it has one
(:func:`shadowed_core`, :func:`not_built_reason`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import json
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import unquote, urlsplit

import numpy as np
import pinocchio as pin

from ..common.validation import check_finite_vector, check_positive
from ..model.derivatives import EulerStepDerivatives, ReducedDerivatives
from ..model.robot import MobileManipulator
from ..results.result import SERIES

#: The environment variable that turns the compiled core off ("off", "0", "no").
CORE_ENV: str = "MOBMAN_PIN_CORE"

#: Wall time [s] the core runs before handing back to Python, which then
#: handles Ctrl-C and SIGTERM and reports progress.
SLICE_SECONDS: float = 0.02

#: How a user builds the core: installing the package from its sources.
BUILD_HINT: str = "pip install ."

#: How a contributor rebuilds the core of an editable install after cpp/ changed
#: (docs/guide/contributing.md).
REBUILD_HINT: str = "pip install -e '.[test]'"

#: How a user makes a checkout the installed package (its core built into the environment).
EDITABLE_HINT: str = "pip install -e ."

#: The extension's import name: the top-level package's ``_core``.
_CORE_MODULE = f"{__package__.partition('.')[0]}._core"

_SOURCES = Path(__file__).resolve().parents[2] / "cpp"

#: The folder of the package this module was imported from.
_PACKAGE_DIR = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class InstalledCore:
    """A compiled core installed in the environment that the imported package did not load.

    Attributes:
        path: The core's file.
        editable: The checkout an editable install serves ("" for a regular install).
        same_checkout: Whether that checkout is the one imported (its import
            redirect, which serves the core, was then not used).
    """

    path: Path
    editable: str = ""
    same_checkout: bool = False


def shadowed_core(here: Path | None = None, paths: list[str] | None = None) -> InstalledCore | None:
    """The installed distribution's compiled core, when the package imported
    from the folder ``here`` has none.

    Args:
        here: The imported package's folder (None: this one's, ``mobman_pin/``).
        paths: Where to look for installed distributions (None: ``sys.path``).

    Returns:
        The core found, or None: nothing installed, an install without a
        core (or whose core file is missing), the package imported is the
        installed one, or ``here`` has a core of its own.
    """
    here = _PACKAGE_DIR if here is None else here
    package = here.name
    if any(here.glob("_core*")):
        return None
    try:
        found = list(
            importlib.metadata.distributions(name=package)
            if paths is None
            else importlib.metadata.distributions(name=package, path=paths)
        )
    except Exception:  # a broken metadata folder says nothing about the core
        return None
    for dist in found:
        files = [Path(str(dist.locate_file(f))) for f in dist.files or () if f.parts[:1] == (package,)]
        core = next((f for f in files if f.name.startswith("_core.") and f.is_file()), None)
        if core is None or core.parent.resolve() == here.resolve():
            continue
        editable = _editable_folder(dist)
        same = bool(editable) and Path(editable).resolve() == here.parent.resolve()
        return InstalledCore(core, editable, same)
    return None


def _editable_folder(dist: importlib.metadata.Distribution) -> str:
    """The folder an editable install serves (its direct_url.json), or ""."""
    try:
        record = json.loads(dist.read_text("direct_url.json") or "{}")
    except ValueError:
        return ""
    if not isinstance(record, dict) or not isinstance(record.get("dir_info"), dict):
        return ""
    url = urlsplit(str(record.get("url", "")))
    if not record["dir_info"].get("editable") or url.scheme != "file":
        return ""
    return unquote(url.path)


def not_built_reason(installed: InstalledCore | None, here: Path | None = None) -> str:
    """Why no core loaded when the package has no ``_core`` (``installed``:
    :func:`shadowed_core`'s answer): not built, or built in the installed
    package that the checkout ``here`` (None: this package's folder) shadows."""
    here = _PACKAGE_DIR if here is None else here
    if installed is None:
        return f"not built ({BUILD_HINT} builds it where a C++ compiler is present)"
    if installed.same_checkout:
        return (
            f"the editable install of this checkout has a core ({installed.path}), but its import redirect "
            "did not serve it (this interpreter did not run the install's .pth file in site-packages)"
        )
    where = f"an editable install of {installed.editable}" if installed.editable else f"in {installed.path.parent}"
    return (
        f"this checkout ({here}) shadows the installed {here.name} ({where}, which has the core): "
        f"run from another folder, use the `mobman` command, or install editable ({EDITABLE_HINT})"
    )


def _source_digest() -> str | None:
    """The digest CMakeLists.txt computes of cpp/*.hpp and cpp/*.cpp, if
    this is a source checkout (None in an installed package)."""
    files = sorted(p for p in _SOURCES.glob("*") if p.suffix in (".hpp", ".cpp"))
    if not files:
        return None
    text = "".join(f"{p.name} {hashlib.sha256(p.read_bytes()).hexdigest()}\n" for p in files)
    return hashlib.sha256(text.encode()).hexdigest()


def _turned_off() -> str:
    """Why the core is turned off by :data:`CORE_ENV` ("" when it is not)."""
    if os.environ.get(CORE_ENV, "").strip().lower() in ("off", "0", "no", "false"):
        return f"turned off by {CORE_ENV}={os.environ[CORE_ENV]}"
    return ""


def _why_not_usable(module, error: BaseException | None) -> str:
    """Why the imported core (or its import's ``error``) cannot be used; "" when it can."""
    if isinstance(error, ModuleNotFoundError):
        if error.name != _CORE_MODULE:
            return f"the core does not load: {error}"
        return not_built_reason(shadowed_core())  # or built, in an installed package the checkout shadows
    if isinstance(error, subprocess.CalledProcessError):
        command = " ".join(error.cmd) if isinstance(error.cmd, list) else str(error.cmd)
        return f"the editable install's rebuild failed ({command} exited with {error.returncode})"
    if error is not None:
        return f"the core does not load: {error}"
    digest = _source_digest()
    if digest is not None and digest != module.SOURCE_DIGEST:
        return f"built from other sources than cpp/ holds now: rebuild it with {REBUILD_HINT}"
    if tuple(module.SERIES) != SERIES:
        return f"it writes the series {tuple(module.SERIES)}, not results.SERIES {SERIES}"
    return ""


def _load():
    """(module, "") or (None, why the core cannot be used): the switch
    (:data:`CORE_ENV`, before any import: a core turned off is never
    imported, nor rebuilt by an editable install), the import, then
    :func:`_why_not_usable`."""
    if off := _turned_off():
        return None, off
    module, error = None, None
    try:
        module = importlib.import_module(_CORE_MODULE)
    except (ImportError, OSError, subprocess.CalledProcessError) as exc:
        error = exc
    why = _why_not_usable(module, error)
    return (None, why) if why else (module, "")


_loaded, _why_not = _load()
if TYPE_CHECKING:
    # mypy checks every call into the core against its stub (mobman_pin/_core.pyi,
    # nanobind's stubgen of the built module; tests/test_core_stub.py keeps it the module's)
    from .. import _core
else:
    _core = _loaded


def available() -> bool:
    """Whether the compiled core is built, loads and matches the sources."""
    return _core is not None


def status(note: str = "") -> str:
    """One line for ``mobman info``: where the core is, or why it is not
    used, with a ``note`` inside the parentheses."""
    note = f"; {note}" if note else ""
    if _core is None:
        return f"python only ({_why_not}{note})"
    return f"compiled core available ({Path(_core.__file__).name}{note})"


def unavailable_reason() -> str:
    """Why the core cannot be used ("" when it can)."""
    return _why_not


def fields(kind) -> tuple[str, ...]:
    """The fields of one of the core's bound settings structs (``_core.Outputs``, ...)."""
    return tuple(sorted(name for name, value in vars(kind).items() if isinstance(value, property)))


def fill(kind, values: dict, what: str):
    """A bound settings struct of the core filled field by field from the
    settings a component hands over; nested tables fill nested structs, and
    a nested ``(name, table)`` fills the core's class of that name (a control
    law's twin, ``OuterLoop.core_settings``). Every field must be given: a
    field left out is an error, never a silent zero, except in a struct
    that holds several kinds (a ``kind`` field: a reference, a disturbance
    part; ``hold``: the arm reference held or on its circle), whose other
    kinds' fields are left out and keep zero; a ``kind`` names a value of
    the struct's kind enum.

    Raises:
        ValueError: A field the struct lacks or one it needs left out, a
            value of the wrong type or shape (refused by the binding), or a
            kind or class the core does not have; the message names ``what``
            and the field.
    """
    out = kind()
    known = fields(kind)
    missing = [name for name in known if name not in values]
    if missing and not _SELECTORS.intersection(known):
        raise ValueError(f"the core's {kind.__name__} needs {', '.join(missing)}, not handed over ({what})")
    for name, value in values.items():
        if name not in known:
            raise ValueError(f"the core's {kind.__name__} has no field {name!r} ({what})")
        current = getattr(out, name)
        if name == "kind":
            members = type(current).__members__
            if value not in members:
                raise ValueError(f"the compiled core has no {what.split('.')[-1]} {value}")
            value = members[value]
        elif isinstance(value, dict):
            value = fill(getattr(_core, _NESTED[name]), value, f"{what}.{name}")
        elif isinstance(value, tuple):
            twin, table = value
            if not isinstance(getattr(_core, twin, None), type):
                raise ValueError(f"the compiled core has no class {twin!r} ({what}.{name})")
            value = fill(getattr(_core, twin), table, f"{what}.{name}")
        try:
            setattr(out, name, value)
        except TypeError as exc:
            raise ValueError(f"{what}.{name} does not fit the core's {kind.__name__}: {exc}") from exc
    return out


#: The fields that say which of its kinds a struct holds (its other kinds' fields are left out).
_SELECTORS = frozenset({"kind", "hold"})


#: The bound struct of each nested table of the controller's settings.
_NESTED = {
    "outputs": "Outputs",
    "reference": "PlanarReference",
    "arm_reference": "ArmReference",
    "redundancy": "Redundancy",
    "observer": "Observer",
    "qp": "QPSettings",
}


def robot(robot: MobileManipulator):
    """The C++ model of a robot (its joints, placements, inertias, the end
    effector), or a string saying why the core cannot represent it."""
    model = robot.model
    joints = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        inertia = model.inertias[j]
        axis = np.asarray(getattr(joint.extract(), "axis", np.zeros(3)), dtype=float).reshape(3)
        joints.append(
            fill(
                _core.JointSpec,
                {
                    "type": joint.shortname(),
                    "parent": int(model.parents[j]),
                    "placement": model.jointPlacements[j].homogeneous,
                    "axis": axis,
                    "mass": float(inertia.mass),
                    "lever": np.array(inertia.lever),
                    "inertia": np.array(inertia.inertia),
                },
                f"joint {model.names[j]}",
            )
        )
    frame = model.frames[robot.end_effector_id]
    try:
        built = _core.Robot(
            joints,
            int(frame.parentJoint),
            frame.placement.homogeneous,
            np.array(model.gravity.linear),
            np.array(model.armature, dtype=float),
        )
    except ValueError as exc:
        return str(exc)
    layout = [(model.joints[j].idx_q, model.joints[j].nq) for j in range(1, model.njoints)]
    if built.joint_layout() != layout:
        return "the C++ model's joint layout differs from Pinocchio's in Python"
    return built


_compiled_robot = robot


class CompiledDerivatives:
    """The compiled twin of :mod:`mobman_pin.model.derivatives` for one robot.

    The same derivatives of the reduced forward dynamics (eq. 5) and of one
    symplectic Euler step, with the same conventions and shapes, returned as
    the same :class:`~mobman_pin.model.derivatives.ReducedDerivatives` and
    :class:`~mobman_pin.model.derivatives.EulerStepDerivatives`, computed by
    ``_core.Robot`` (cpp/robot.cpp: Pinocchio's C++ ``computeRNEADerivatives``
    and ``dIntegrate``, M~'s Cholesky; docs/design.md, section 20). The C++
    model is built once, from the robot as it is now (:func:`robot`): a
    change to ``robot.model`` afterwards is not seen; build another. Calls
    compute in the C++ model's own data, one at a time, as the Python twin
    computes in ``robot.data`` by default.

    Raises:
        RuntimeError: The compiled core is not usable (:func:`status`).
        ValueError: The core cannot represent the robot (a joint type it lacks).
    """

    def __init__(self, robot: MobileManipulator):
        if _core is None:
            raise RuntimeError(f"the compiled core is not usable: {_why_not}")
        built = _compiled_robot(robot)
        if isinstance(built, str):
            raise ValueError(built)
        self.robot = robot
        self._twin = built
        self._S = np.asfortranarray(robot.S, dtype=float)  # read by the core in place, without a copy

    def _torque(self, q, eta, tau, d, check: bool):
        robot = self.robot
        if check:
            q, eta = robot.check_state(q, eta)
            tau = check_finite_vector("tau", tau, robot.k)
            if d is not None:
                d = check_finite_vector("d", d, robot.k)
        return q, eta, (tau if d is None else tau + d)

    def forward_dynamics(
        self, q: np.ndarray, eta: np.ndarray, tau: np.ndarray, d: np.ndarray | None = None, *, check: bool = True
    ) -> np.ndarray:
        """etadot = M~^-1 (tau + d - C~) (k,), eq. 5 (``robot.forward_dynamics``'s twin)."""
        q, eta, torque = self._torque(q, eta, tau, d, check)
        return self._twin.forward_dynamics(q, eta, torque, self._S)

    def forward_dynamics_derivatives(
        self, q: np.ndarray, eta: np.ndarray, tau: np.ndarray, d: np.ndarray | None = None, *, check: bool = True
    ) -> ReducedDerivatives:
        """etadot and its Jacobians with respect to q, eta and tau, as
        :func:`mobman_pin.model.derivatives.forward_dynamics_derivatives`.

        Raises:
            ConfigurationError: q, eta, tau or d of the wrong size or not
                finite, or q's rotations not unit pairs (when ``check``).
            ValueError: Arrays of the wrong size (refused by the core, without ``check``).
        """
        q, eta, torque = self._torque(q, eta, tau, d, check)
        etadot, dq, deta, dtau = self._twin.forward_dynamics_derivatives(q, eta, torque, self._S)
        return ReducedDerivatives(etadot=etadot, detadot_dq=dq, detadot_deta=deta, detadot_dtau=dtau)

    def euler_step_derivatives(
        self,
        q: np.ndarray,
        eta: np.ndarray,
        tau: np.ndarray,
        dt: float,
        d: np.ndarray | None = None,
        *,
        check: bool = True,
    ) -> EulerStepDerivatives:
        """One symplectic Euler step of length dt [s] and its Jacobians Fx, Fu,
        as :func:`mobman_pin.model.derivatives.euler_step_derivatives`.

        Raises:
            ConfigurationError: A state, torque or disturbance that is not valid (when ``check``).
            ParameterError: dt not a positive number (when ``check``).
            ValueError: Arrays of the wrong size (refused by the core, without ``check``).
        """
        if check:
            dt = check_positive("dt", dt, "must be a positive number of seconds")
        q, eta, torque = self._torque(q, eta, tau, d, check)
        q_next, eta_next, Fx, Fu, etadot, dq, deta, dtau = self._twin.euler_step_derivatives(
            q, eta, torque, float(dt), self._S
        )
        dynamics = ReducedDerivatives(etadot=etadot, detadot_dq=dq, detadot_deta=deta, detadot_dtau=dtau)
        return EulerStepDerivatives(q=q_next, eta=eta_next, Fx=Fx, Fu=Fu, dynamics=dynamics)

    def time_calls(self, q: np.ndarray, eta: np.ndarray, tau: np.ndarray, dt: float, repeats: int) -> dict:
        """Mean time [us] of the core's forward dynamics, derivatives and Euler
        step with Fx, Fu, each timed in C++ over ``repeats`` calls (no Python in the loop)."""
        q, eta, torque = self._torque(q, eta, tau, None, True)
        return dict(self._twin.time_derivatives(q, eta, torque, self._S, float(dt), int(repeats)))


def derivatives(robot: MobileManipulator) -> CompiledDerivatives | str:
    """The compiled twin of the reduced dynamics' derivatives for ``robot``
    (:class:`CompiledDerivatives`), or a string saying why there is none
    (the core is not usable, or cannot represent the robot)."""
    if _core is None:
        return f"the compiled core is not usable: {_why_not}"
    try:
        return CompiledDerivatives(robot)
    except ValueError as exc:
        return str(exc)


def reduction(robot: MobileManipulator) -> dict:
    """The null-space matrix S and where eta's joints live in q."""
    return {
        "S": robot.S,
        "q_index": robot.joint_q_indices.astype(np.int32),
        "continuous": robot.continuous_joints.astype(np.int32),
        "q_neutral": pin.neutral(robot.model),
    }


def check_part(part: dict) -> dict:
    """A disturbance part whose sines' lists the core reads side by side
    (cpp/signals.hpp) have one length.

    Raises:
        ValueError: They do not (a record changed past its own checks).
    """
    if part.get("kind") == "sines":
        lengths = {name: len(part[name]) for name in ("amplitudes", "frequencies", "phases")}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"the disturbance's sines have {lengths} entries, which must be equal")
    return part


def structs(
    robot_reduction: dict,
    controller: dict,
    disturbance: list,
    sensors: dict | None,
    actuators: dict | None,
    friction: dict | None,
    timing: dict,
) -> dict:
    """The core's bound settings structs of a run, by the name
    ``_core.Simulation`` takes them, from the components' settings.

    Raises:
        ValueError: As :func:`fill`.
    """
    optional = {
        "sensors": ("Sensors", sensors),
        "actuators": ("Actuators", actuators),
        "friction": ("Friction", friction),
    }
    return {
        "reduction": fill(_core.Reduction, robot_reduction, "reduction"),
        # a called-back policy's run hands over no controller: the core's default, never stepped
        "controller": fill(_core.ControllerSettings, controller, "controller")
        if controller
        else _core.ControllerSettings(),
        "disturbance": [fill(_core.DisturbancePart, check_part(part), "disturbance") for part in disturbance],
        **{
            name: None if values is None else fill(getattr(_core, kind), values, name)
            for name, (kind, values) in optional.items()
        },
        "timing": fill(_core.Timing, timing, "timing"),
    }


def simulation(
    plant_robot,
    nominal_robot,
    robot_reduction: dict,
    controller: dict,
    disturbance: list,
    sensors: dict | None,
    actuators: dict | None,
    friction: dict | None,
    timing: dict,
    q0: np.ndarray,
    eta0: np.ndarray,
):
    """A compiled run, ready to advance once it is given its first window of
    samples: ``set_window(buffers, first, rows, noise)``, the recorder's
    arrays for the samples [first, first + rows) in the order of
    :data:`~mobman_pin.results.result.SERIES` (one row each; their widths are
    checked) and the sensors' noise of their readings; ``advance`` returns
    when they are done.

    Raises:
        ValueError: Settings the core does not take (:func:`fill`), or a
            controller's settings whose sizes do not fit each other or the
            model (checked by the compiled controller's own constructor,
            ``_core.ControllerPolicy``, the one rule for both).
    """
    settings = structs(robot_reduction, controller, disturbance, sensors, actuators, friction, timing)
    if controller:  # not a called-back policy: the sizes the core would index by, checked before it runs
        _core.ControllerPolicy(nominal_robot, settings["reduction"], settings["controller"])
    return _core.Simulation(plant_robot, nominal_robot, **settings, q0=q0, eta0=eta0)


def controller_policy(nominal_robot, robot_reduction: dict, controller: dict):
    """The compiled decoupling controller on its own (``_core.ControllerPolicy``),
    on the C++ model ``nominal_robot`` (:func:`robot`), from the reduction's
    and the controller's settings (:func:`reduction`,
    ``DecouplingController.core_settings``), from a reset: a policy any
    Python loop calls once per sample (:mod:`mobman_pin.sim.compiled_policy`).

    Raises:
        ValueError: Settings the core does not take (:func:`fill`) or whose
            sizes do not fit each other (named by the core).
    """
    return _core.ControllerPolicy(
        nominal_robot,
        fill(_core.Reduction, robot_reduction, "reduction"),
        fill(_core.ControllerSettings, controller, "controller"),
    )


def torque_qp(settings: dict):
    """The torque QP's compiled twin (``_core.TorqueQP``, cpp/qp.cpp) from
    ``TorqueQP.core_settings()`` (:mod:`mobman_pin.control.torque_qp`), from a reset.

    Raises:
        ValueError: Settings the core does not take (:func:`fill`) or whose
            sizes do not fit each other (named by the core).
    """
    return _core.TorqueQP(fill(_core.QPSettings, settings, "torque QP"))


def statuses() -> dict[str, int]:
    """The core's run statuses by name."""
    return {name: getattr(_core, name) for name in ("RUNNING", "COMPLETED", "DIVERGED", "BAD_TORQUE", "SINGULAR")}


def write_back(sim, controller) -> None:
    """Leave a decoupling controller, its control law and its observer in
    the state its compiled run ``sim`` ended in, as the Python loop leaves them."""
    controller.set_state(np.asarray(sim.tau_previous), sim.damped_samples)
    controller.law.set_state(np.asarray(sim.law_state))
    if getattr(controller, "qp", None) is not None:
        controller.unsolved_samples = int(sim.unsolved_samples)
    observer = controller.observer
    if observer is not None:
        state = sim.observer_state
        observer.set_state(*state[:2], state[2] if state[3] else None)
