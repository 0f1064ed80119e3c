"""Which loop runs a simulation: the compiled core's twins of the Python components.

Every component the compiled core (:mod:`mobman_pin.compiled.bridge`, ``cpp/``)
implements is listed in :data:`TWINS` by its EXACT type, with the C++ code
that stands for it: a subclass is not its parent (it may override what the
core would compute instead), and a component that is not listed, a
user-written policy included, has no twin. ``backend="auto"`` runs the
compiled core when every component of the run has a twin and the core
is built, and the compiled plant with the policy called back in Python when
only the policy's components lack one (:func:`callback_reason`); otherwise
the Python loop runs and the result's
``backend_reason`` says why in one line. ``backend="compiled"`` refuses
such a run with a ParameterError that names the component.
"""

from __future__ import annotations

import functools
import types

from ..compiled import bridge as core
from ..compiled.loop import refuse
from ..control.controller import DecouplingController
from ..control.laws.base import PDLaw
from ..control.laws.registry import ENTRIES
from ..control.observer import DisturbanceObserver
from ..control.outputs import DecouplingOutputs
from ..control.references import ArmCircle, Circle, FigureEight, HoldArm, StraightLine
from ..control.torque_qp import TorqueQP
from ..model.robot import MobileManipulator
from ..results.result import LOOPS
from .actuation import Actuators
from .disturbances import Combined, Impact, NoDisturbance, Vibratory
from .friction import Friction
from .sensing import Sensors

#: Which loop runs: the compiled core where it can ("auto"), or one of them.
BACKENDS = ("auto", *LOOPS)

#: The C++ twin of each Python component type the compiled core implements,
#: by exact type (cpp/control.hpp, cpp/signals.hpp, cpp/physical.hpp).
TWINS: dict[type, str] = {
    DecouplingController: "Controller",
    DecouplingOutputs: "Outputs",
    DisturbanceObserver: "Observer",
    TorqueQP: "TorqueQP",
    PDLaw: "Controller (kp, kd: eq. 18)",
    **{entry.law: f"{entry.law.twin} (cpp/laws.hpp)" for entry in ENTRIES.values() if entry.law.twin},
    Circle: "PlanarReference::kCircle",
    FigureEight: "PlanarReference::kFigureEight",
    StraightLine: "PlanarReference::kLine",
    HoldArm: "ArmReference (hold)",
    ArmCircle: "ArmReference",
    NoDisturbance: "Disturbance (no part)",
    Vibratory: "DisturbancePart::kSines",
    Impact: "DisturbancePart::kPulses",
    Combined: "Disturbance (the sum of its parts)",
    Sensors: "Sensors",
    Actuators: "Actuators",
    Friction: "Friction",
    MobileManipulator: "Robot",
}

#: backend_reason of a run on the compiled core.
COVERED = "compiled: every component of the run has a twin in the compiled core"

#: backend_reason of a run asked to run in Python.
ASKED_FOR_PYTHON = 'python: backend="python" was asked for'


def components(
    policy: object,
    disturbance: object = None,
    sensors: object = None,
    actuators: object = None,
    friction: object = None,
    plant: object = None,
) -> list[tuple[str, object]]:
    """(role, component) of every part of a run the compiled core would have
    to implement: the policy and, for a decoupling controller, its outputs,
    observer, references and control law; the disturbance and each part of a sum; the
    physical robot's models that are switched on."""
    found = [("policy", policy)]
    if type(policy) is DecouplingController:
        found += [
            ("nominal model", policy.robot),
            ("outputs", policy.outputs),
            ("reference", policy.reference),
            ("arm reference", policy.arm_reference),
            ("control law", policy.law),
        ]
        if policy.qp is not None:  # without a twin, the Python loop (a called-back policy's QP series are not kept)
            found.append(("torque QP", policy.qp))
        if policy.observer is not None:
            found.append(("observer", policy.observer))
            if policy.observer.robot is not policy.robot:  # the core's observer uses the controller's model
                found.append(("observer's model (not the controller's)", ForeignModel()))
    pending = [] if disturbance is None else [disturbance]
    while pending:
        part = pending.pop(0)
        found.append(("disturbance", part))
        if type(part) is Combined:
            pending.extend(part.parts)
    if sensors is not None and getattr(sensors, "enabled", True):
        found.append(("sensors", sensors))
    if actuators is not None and getattr(actuators, "active", True):
        found.append(("actuators", actuators))
    if friction is not None and getattr(friction, "active", True):
        found.append(("friction", friction))
    if plant is not None:
        found.append(("plant", plant))
    return found


def missing_twin(
    policy: object,
    disturbance: object = None,
    sensors: object = None,
    actuators: object = None,
    friction: object = None,
    plant: object = None,
) -> str:
    """Why the compiled core cannot run these components ("" when every one
    has a twin): the first without one, named by its role and class."""
    missing = _without_twin(components(policy, disturbance, sensors, actuators, friction, plant))
    return _no_twin(*missing[0]) if missing else ""


class ForeignModel:
    """Stands for an observer built on another model than its controller's,
    which the compiled core has no twin of (it runs both on one model)."""


def patched(component: object) -> bool:
    """Whether an instance carries a function of its own (a method replaced
    on the instance, which the core's twin of its type would not run)."""
    return (
        any(
            isinstance(value, (types.FunctionType, types.MethodType, functools.partial))
            for value in vars(component).values()
        )
        if hasattr(component, "__dict__")
        else False
    )


def described(component: object) -> str:
    """A component's class, and whether a method of it is replaced on the instance."""
    return type(component).__qualname__ + (" with a method replaced on the instance" if patched(component) else "")


def _without_twin(found: list[tuple[str, object]]) -> list[tuple[str, object]]:
    """The (role, component) pairs of ``found`` whose type has no twin in
    :data:`TWINS`, or that carry a function of their own (:func:`patched`)."""
    return [(role, component) for role, component in found if type(component) not in TWINS or patched(component)]


def _no_twin(role: str, component: object) -> str:
    """That ``component``, in its ``role``, has no twin in the compiled core."""
    name = described(component)
    if role == "policy":
        return (
            f"the policy {name} has no twin in the compiled core (a user-written policy or a "
            'subclass of DecouplingController runs on the compiled plant only under backend="auto")'
        )
    return f"the {role} {name} has no twin in the compiled core (only the shipped types, not subclasses)"


def controller_missing_twin(controller: object) -> str:
    """Why the compiled core has no twin of this controller to run as a
    policy of a Python loop (:mod:`mobman_pin.sim.compiled_policy`; "" when
    it has one): the controller itself or the first of its outputs,
    references and observer without a twin, by exact type."""
    missing = _without_twin(components(controller))
    if not missing:
        return ""
    role, component = missing[0]
    if role == "policy":
        return (
            f"the policy {type(component).__qualname__} has no twin in the compiled core "
            "(only DecouplingController itself, not a subclass or another policy)"
        )
    return _no_twin(role, component)


#: The roles of the components a called-back Python policy brings with it.
POLICY_ROLES = frozenset(
    {
        "policy",
        "nominal model",
        "outputs",
        "reference",
        "arm reference",
        "control law",
        "observer",
        "observer's model (not the controller's)",
    }
)


def callback_reason(
    requested: str,
    policy: object,
    disturbance: object = None,
    sensors: object = None,
    actuators: object = None,
    friction: object = None,
    plant: object = None,
) -> str:
    """The backend_reason of a run on the compiled plant whose policy the
    core calls back in Python ("" when the run is not one): under
    backend="auto", with the core usable, when the only components without
    a twin are the policy's (a user-written policy, a subclass, or a
    decoupling controller with a component of its own)."""
    if requested != "auto" or core.unavailable_reason():
        return ""
    missing = _without_twin(components(policy, disturbance, sensors, actuators, friction, plant))
    if not missing or any(role not in POLICY_ROLES for role, _ in missing):
        return ""
    role, component = missing[0]
    return (
        f"compiled plant, Python policy: the {role} {described(component)} has no twin in the compiled "
        "core, which calls the policy back once per control sample"
    )


def _plant_missing_twin(
    disturbance: object, sensors: object, actuators: object, friction: object, plant: object = None
) -> str:
    """As :func:`missing_twin`, over the components of the run but its policy's."""
    missing = _without_twin(components(None, disturbance, sensors, actuators, friction, plant)[1:])
    return _no_twin(*missing[0]) if missing else ""


def python_reason(
    requested: str,
    policy: object,
    disturbance: object = None,
    sensors: object = None,
    actuators: object = None,
    friction: object = None,
    plant: object = None,
) -> str:
    """Why the Python loop runs ("" when the compiled core runs), in one line.

    Raises:
        ParameterError: ``requested`` is "compiled" and the core cannot run
            this (it names the component, or says why the core is unusable).
    """
    if requested == "python":
        return ASKED_FOR_PYTHON
    why = missing_twin(policy, disturbance, sensors, actuators, friction, plant)
    if why and requested == "auto":  # name the plant's component first: the policy alone would be called back
        why = _plant_missing_twin(disturbance, sensors, actuators, friction, plant) or why
    if why and callback_reason(requested, policy, disturbance, sensors, actuators, friction, plant):
        return ""  # the compiled plant, calling the policy back
    if not why and core.unavailable_reason():
        why = f"the compiled core is not usable ({core.unavailable_reason()})"
    if why and requested == "compiled":
        refuse(why)
    return f"python: {why}" if why else ""


def loop_status() -> str:
    """One line for ``mobman info``: which loop runs a run under backend="auto"."""
    if core.unavailable_reason():
        return core.status("the Python loop runs every run")
    return core.status(
        "it runs every run whose components all have a C++ twin, and calls a user-written policy "
        "or subclass back in Python on the compiled plant"
    )


#: backend_reason of a run on the MuJoCo plant (:mod:`mobman_pin.mujoco.loop`).
MUJOCO_PLANT = "python: the MuJoCo plant runs in the Python loop (the compiled core steps only the rolling plant)"


def mujoco_reason(requested: str) -> str:
    """The backend_reason of a run on the MuJoCo plant, which only the Python loop runs.

    Raises:
        ParameterError: ``requested`` is "compiled".
    """
    if requested == "compiled":
        refuse("the MuJoCo plant has no twin there (it steps only the rolling-constraint plant); use auto or python")
    return MUJOCO_PLANT
