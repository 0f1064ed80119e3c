"""The input-output decoupling controller with a PD outer loop (eqs. 16-18).

Per sample:

    zeta = yd'' - Kd (ydot - yd') - Kp (y - yd)          (eq. 18)
    u    = Phi^-1 (zeta - Phidot eta)                    (eqs. 16-17)
    tau  = E~^-1 (M~ u + C~ - F~ d_hat)                  (computed torque)

When Phi_r has more columns than rows (a redundant arm), Phi^-1 becomes the
dynamically consistent inverse and a posture acts in the null space:

    Phi# = M~^-1 Phi^T (Phi M~^-1 Phi^T)^-1,   N = I - Phi# Phi
    u    = Phi# (zeta - Phidot eta) + N u0

with u0 a joint-space PD toward a posture (default th*) plus a push away from
the joint limits (:class:`Redundancy`). Since Phi N = 0, the posture never
disturbs the outputs: Phi u + Phidot eta = zeta whatever u0. Gravity is in C~.
Near a singularity (cond Phi_r above ``singular_condition``) the inverse is
damped: Phi M~^-1 Phi^T + lambda^2 (trace / p) I (damped least squares).

on the controller's own nominal model (E~ = F~ = I in eta coordinates). With
no observer (PD) d_hat = 0; with one (PD-DOB) d_hat comes from it, fed with
the torque that reached the plant over the last period: the simulator reports
it through :meth:`DecouplingController.observe_applied` (saturated and lagged
when actuators are modelled; the commanded torque otherwise).

zeta comes from the controller's control law (``law``, an
:class:`~mobman_pin.control.laws.base.OuterLoop` composed into it): eq. 18 by
default (:class:`~mobman_pin.control.laws.base.PDLaw`), or the law
``controller.law`` names (:mod:`mobman_pin.control.laws.registry`: PID, sliding mode,
super-twisting, time-delay estimation, ADRC; docs/design.md, section 18).
The torque comes from the allocation ``controller.allocation`` names: the
decoupling law above (eqs. 16-17) or the torque-limited QP around it
(:mod:`mobman_pin.control.torque_qp`); any law with either.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ..common.locations import TUNED_LAWS_FILE
from ..common.validation import choice, number, numbers, per_joint
from ..exceptions import MobmanError, ParameterError
from ..model import paper
from ..model.robot import MobileManipulator
from .laws.base import OuterLoop, PDLaw
from .laws.registry import LAW_KINDS, LAWS, build_law, check_keys
from .laws.tuned import GAINS_CHOICES, tuned_keys
from .mpc.settings import MPC_ALLOCATION, MPCSettings
from .observer import DisturbanceObserver
from .outputs import DecouplingOutputs, arm_limits, exceeds_condition
from .policy import ControlStep
from .references import ArmReference, HoldArm
from .torque_qp import ALLOCATIONS, RATE_FROM_LAG, QPSolution, TorqueQP, check_bounds

#: Every ``controller.allocation``: the decoupling law, the torque QP around
#: it, and model-predictive control over a horizon (:mod:`mobman_pin.control.mpc`).
CONTROLLER_ALLOCATIONS = (*ALLOCATIONS, MPC_ALLOCATION)


def deprecated_kind(kind: str) -> tuple[str, str]:
    """(``controller.law``, ``controller.allocation``) for the old
    ``controller.kind``: "decoupling" and "qp" are the paper's PD with that
    allocation, a law's name is that law with the decoupling law.

    Raises:
        ParameterError: A name that was never a kind.
    """
    if kind == "gpi":  # a name of the comparison's tables, not a kind of its own
        raise ParameterError("controller.kind", kind, "the GPI observer is law = 'adrc' with order = 2")
    choice("controller.kind", kind, (*ALLOCATIONS, *LAW_KINDS))
    return ("pd", kind) if kind in ALLOCATIONS else (kind, ALLOCATIONS[0])


@dataclass(frozen=True)
class ControllerSettings:
    """The controller's settings (``[controller]``): the control law that
    computes the outputs' acceleration (eq. 18 for the paper's PD, or
    another law with its own keys), and the allocation that maps it to
    torques; any law with either allocation.

    Attributes:
        kp: Proportional gain(s) in [1/s^2]; the paper's 100.
        kd: Derivative gain(s) in [1/s]; the paper's 70.
        law: "pd" (the paper's eq. 18) or a law of
            :data:`~mobman_pin.control.laws.registry.LAW_KINDS` in its place:
            "pid" (:mod:`mobman_pin.control.laws.pid`), "smc" or "super_twisting"
            (:mod:`mobman_pin.control.laws.sliding_mode`), "tde" (:mod:`mobman_pin.control.laws.tde`),
            "adrc" (:mod:`mobman_pin.control.laws.adrc`); docs/design.md, section 18.
        allocation: "decoupling" (the paper's law, eqs. 16-17), "qp" (the
            torque-limited QP around it, :mod:`mobman_pin.control.torque_qp`;
            docs/design.md, section 17) or "mpc" (model-predictive control
            over a horizon, :mod:`mobman_pin.control.mpc`; docs/design.md,
            section 22; law "pd" only, whose gains track the plan when
            ``mpc.between_updates = "decoupling"``).
        kind: The old single key (deprecated, kept for one release):
            "decoupling" and "qp" mean law = "pd" with that allocation, a
            law's name that law with allocation = "decoupling". It is read
            into ``law`` and ``allocation`` and left None, with one warning
            naming the new keys.
        tau_min, tau_max: The QP's torque bounds [N m] (allocation "qp"),
            one per joint in eta order; None: -+ the actuators' limits
            (``actuators.limits``).
        weights: The QP's weight of each output row [-] (one number: all).
        tau_rate: The QP's torque-rate bound [N m/s], one or one per joint;
            "lag": each joint's range over the actuators' time constant,
            (tau_max - tau_min) / actuators.lag, the fastest a first-order
            lag driven within the bounds changes; None: no rate bound.
        ki: "pid": Ki [1/s^3] (one or one per output, >= 0); None:
            :data:`mobman_pin.control.laws.pid.KI` (36.1).
        integral_limit: "pid": the clamp on |integral of e| [m s] (> 0);
            None: no clamp.
        surface_slope: "smc", "super_twisting": Lambda [1/s] (> 0); None:
            :data:`mobman_pin.control.laws.sliding_mode.SURFACE_SLOPE` (1.46).
        switching_gain: "smc": K [m/s^2] (> 0); None: 50
            (:data:`mobman_pin.control.laws.sliding_mode.SWITCHING_GAIN`).
        boundary_layer: "smc": phi [m/s] (> 0); None: 0.73
            (:data:`mobman_pin.control.laws.sliding_mode.BOUNDARY_LAYER`).
        k1, k2: "super_twisting": k1 [m^(1/2)/s^2] and k2 [m/s^3] (> 0, given
            together); None: 30 and 440 (:data:`mobman_pin.control.laws.sliding_mode.K1`, ``K2``).
        m_bar: "tde": M_bar's diagonal [kg m^2] (one or one per joint, > 0);
            None: ``m_bar_scale`` mu diag M~ at the first sample, mu =
            lambda_min(D^-1/2 M~ D^-1/2), D = diag M~ (:func:`mobman_pin.control.laws.tde.rule`).
        m_bar_scale: "tde": that rule's scale [-] (> 0; < 2 keeps the
            stability condition at M~); None: 0.15
            (:data:`mobman_pin.control.laws.tde.M_BAR_SCALE`).
        omega_c: "adrc": the controller's bandwidth [rad/s] (> 0); None:
            sqrt(Kp) / 2 = 5 (:data:`mobman_pin.control.laws.adrc.OMEGA_C`).
        omega_o: "adrc": the observer's bandwidth [rad/s] (> 0); None:
            50 omega_c = 250 (:data:`mobman_pin.control.laws.adrc.OMEGA_O`).
        order: "adrc": the observer's extended states m, an integer 1..4
            (1: the extended state observer, > 1: GPI); None: 1.
        gains: A law's gains: "default" (each key as given, or its
            default above) or "tuned" (the keys of the law's table in
            ``mobman_pin/tuned_laws.toml``, the tuning study's choice at one
            noise budget, fill the keys not given; a key given explicitly
            wins; ADRC of order 2 reads the GPI observer's table);
            :mod:`mobman_pin.control.laws.tuned`. The paper's PD has no
            tuned gains.
        mpc: The model-predictive controller's settings (the table
            ``[controller.mpc]``, an
            :class:`~mobman_pin.control.mpc.settings.MPCSettings`) of
            allocation "mpc"; None elsewhere (the defaults under "mpc").
    """

    kp: float | tuple[float, ...] = paper.KP
    kd: float | tuple[float, ...] = paper.KD
    law: str = LAWS[0]
    allocation: str = ALLOCATIONS[0]
    kind: str | None = None
    tau_min: tuple[float, ...] | None = None
    tau_max: tuple[float, ...] | None = None
    weights: float | tuple[float, ...] = 1.0
    tau_rate: float | tuple[float, ...] | str | None = None
    ki: float | tuple[float, ...] | None = None
    integral_limit: float | tuple[float, ...] | None = None
    surface_slope: float | tuple[float, ...] | None = None
    switching_gain: float | tuple[float, ...] | None = None
    boundary_layer: float | tuple[float, ...] | None = None
    k1: float | tuple[float, ...] | None = None
    k2: float | tuple[float, ...] | None = None
    m_bar: float | tuple[float, ...] | None = None
    m_bar_scale: float | None = None
    omega_c: float | tuple[float, ...] | None = None
    omega_o: float | tuple[float, ...] | None = None
    order: int | None = None
    gains: str = GAINS_CHOICES[0]
    mpc: MPCSettings | None = None

    def __post_init__(self):
        if self.kind is not None:
            self._read_kind(self.kind)
        if self.law == "gpi":
            raise ParameterError("controller.law", self.law, "the GPI observer is law = 'adrc' with order = 2")
        choice("controller.law", self.law, LAWS)
        choice("controller.allocation", self.allocation, CONTROLLER_ALLOCATIONS)
        self._check_mpc()
        choice("controller.gains", self.gains, GAINS_CHOICES)
        if self.gains == "tuned":
            self._fill_tuned()
        rate = self.tau_rate
        if isinstance(rate, str):
            choice("controller.tau_rate", rate, (RATE_FROM_LAG,))
        elif isinstance(rate, (list, tuple, np.ndarray)):
            object.__setattr__(self, "tau_rate", numbers("controller.tau_rate", rate, positive=True))
        elif rate is not None:
            object.__setattr__(self, "tau_rate", number("controller.tau_rate", rate, positive=True))
        for name in ("tau_min", "tau_max"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, numbers(f"controller.{name}", value))
        if self.tau_min is not None and self.tau_max is not None:
            check_bounds(np.array(self.tau_min), np.array(self.tau_max))
        weights = self.weights
        checked = (
            numbers("controller.weights", weights, positive=True)
            if isinstance(weights, (list, tuple, np.ndarray))
            else number("controller.weights", weights, positive=True)
        )
        object.__setattr__(self, "weights", checked)
        if self.allocation != "qp" and (self.tau_min, self.tau_max, self.weights, self.tau_rate) != (
            None,
            None,
            1.0,
            None,
        ):
            raise ParameterError(
                "controller.allocation",
                self.allocation,
                "tau_min, tau_max, weights and tau_rate are settings of allocation = 'qp'",
            )
        for name in ("kp", "kd"):
            value = getattr(self, name)
            key = f"controller.{name}"
            checked = (
                numbers(key, value, positive=True)
                if isinstance(value, (list, tuple, np.ndarray))
                else number(key, value, positive=True)
            )
            object.__setattr__(self, name, checked)
        check_keys(self)

    def _check_mpc(self) -> None:
        """``[controller.mpc]`` read into its record; only with allocation "mpc", which runs law "pd".

        Raises:
            ParameterError: An mpc table with another allocation, a bad
                setting in it, or allocation "mpc" with another law.
        """
        if self.allocation != MPC_ALLOCATION:
            if self.mpc is not None:
                raise ParameterError("controller.mpc", "(a table)", "is the settings of controller.allocation = 'mpc'")
            return
        if self.law != LAWS[0]:
            raise ParameterError(
                "controller.law",
                self.law,
                f"allocation 'mpc' plans the torques itself; its loop tracks the plan with law {LAWS[0]!r} only",
            )
        object.__setattr__(self, "mpc", MPCSettings() if self.mpc is None else MPCSettings.from_table(self.mpc))

    def _read_kind(self, kind: str) -> None:
        """Read the deprecated ``kind`` into ``law`` and ``allocation`` (one
        warning naming the new keys) and leave it None.

        Raises:
            ParameterError: ``kind`` with ``law`` or ``allocation`` set
                otherwise, or a name that was never a kind.
        """
        law, allocation = deprecated_kind(kind)
        for key, value, default in (("law", self.law, LAWS[0]), ("allocation", self.allocation, ALLOCATIONS[0])):
            if value != default and value != (law if key == "law" else allocation):
                raise ParameterError(
                    "controller.kind",
                    kind,
                    f"is the old key of controller.law and controller.allocation; with controller.{key} = "
                    f"{value!r} give the new keys alone",
                )
        warnings.warn(
            f"controller.kind = {kind!r} is deprecated and goes in the next release: write "
            f"controller.law = {law!r} and controller.allocation = {allocation!r}",
            FutureWarning,
            stacklevel=4,
        )
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "allocation", allocation)
        object.__setattr__(self, "kind", None)

    def _fill_tuned(self) -> None:
        """Set the law keys not given from the law's tuned table (``gains = "tuned"``).

        Raises:
            ParameterError: A law without tuned gains, or a tuned gains
                file that cannot be read.
        """
        try:
            table = tuned_keys(self.law, self.order)
        except KeyError:
            laws = ", ".join(k for k in LAW_KINDS)
            raise ParameterError(
                "controller.gains",
                self.gains,
                f"law {self.law!r} has no tuned gains ({TUNED_LAWS_FILE.name} tunes the laws {laws})",
            ) from None
        except MobmanError as exc:
            raise ParameterError("controller.gains", self.gains, str(exc)) from None
        for key, value in table.items():
            if getattr(self, key) is None:  # a key given explicitly wins
                object.__setattr__(self, key, value)

    def control_law(self, p: int, dt: float | None, k: int | None = None) -> OuterLoop:
        """The control law ``law`` names, for p outputs and k joints at the
        control period dt [s] (:func:`mobman_pin.control.laws.registry.build_law`).

        Raises:
            ParameterError: A gain with neither 1 nor p (k: m_bar) entries.
        """
        return build_law(self, p, dt, *self.vectors(p), k)

    def bounds(self, k: int, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The QP's (tau_min, tau_max) (k,) [N m]: as given, or -+ the
        actuators' ``limits`` (k,) (inf where a joint has none).

        Raises:
            ParameterError: A bound list of another length than k, or
                tau_min above tau_max at a joint.
        """
        lo = -np.asarray(limits, dtype=float) if self.tau_min is None else np.array(self.tau_min)
        hi = np.asarray(limits, dtype=float) if self.tau_max is None else np.array(self.tau_max)
        for name, value in (("controller.tau_min", lo), ("controller.tau_max", hi)):
            if len(value) != k:
                raise ParameterError(name, value.tolist(), f"expected {k} numbers, one per joint")
        return check_bounds(lo, hi)

    def rates(self, tau_min: np.ndarray, tau_max: np.ndarray, lag: float) -> np.ndarray | None:
        """The QP's torque-rate bound (k,) [N m/s] for its bounds (k,) [N m]
        and the actuators' time constant ``lag`` [s], or None without one.

        Raises:
            ParameterError: "lag" without a lag or with a joint unbounded.
        """
        if self.tau_rate is None:
            return None
        if self.tau_rate != RATE_FROM_LAG:
            return np.array(self.tau_rate, dtype=float)
        if lag <= 0.0:
            raise ParameterError("controller.tau_rate", RATE_FROM_LAG, "needs actuators.lag > 0 [s]")
        span = np.asarray(tau_max, dtype=float) - np.asarray(tau_min, dtype=float)
        if not np.isfinite(span).all():
            raise ParameterError("controller.tau_rate", RATE_FROM_LAG, "needs finite bounds at every joint")
        return span / lag

    def vectors(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """(Kp, Kd) as (p,) vectors.

        Raises:
            ParameterError: A gain with neither 1 nor p entries.
        """
        return per_joint("controller.kp", self.kp, p), per_joint("controller.kd", self.kd, p)


@dataclass(frozen=True)
class Redundancy:
    """How a redundant arm uses its spare joints (ignored when Phi_r is square).

    Attributes:
        posture_kp: Posture stiffness [1/s^2].
        posture_kd: Posture damping [1/s].
        posture: Target arm angles [rad], one per arm joint; None for th*.
        limit_margin: Fraction of each joint's range, at either end, where
            the limit term pushes back [-].
        limit_gain: Stiffness of that push [1/s^2].
        damping: lambda of the damped least squares [-] (relative: the
            added term is lambda^2 times the mean diagonal of Phi M~^-1 Phi^T).
        singular_condition: cond(Phi_r) above which the damping applies.
    """

    posture_kp: float = 25.0
    posture_kd: float = 10.0
    posture: tuple[float, ...] | None = None
    limit_margin: float = 0.1
    limit_gain: float = 100.0
    damping: float = 0.05
    singular_condition: float = 1e3

    def __post_init__(self):
        for name in ("posture_kp", "posture_kd", "limit_gain", "damping"):
            object.__setattr__(self, name, number(f"redundancy.{name}", getattr(self, name), nonnegative=True))
        if self.posture is not None:
            object.__setattr__(self, "posture", numbers("redundancy.posture", self.posture))
        margin = number("redundancy.limit_margin", self.limit_margin, nonnegative=True)
        if margin >= 0.5:
            raise ParameterError("redundancy.limit_margin", self.limit_margin, "must be below 0.5 (of the range)")
        object.__setattr__(self, "limit_margin", margin)
        object.__setattr__(
            self, "singular_condition", number("redundancy.singular_condition", self.singular_condition, positive=True)
        )
        if self.singular_condition <= 1.0:
            raise ParameterError("redundancy.singular_condition", self.singular_condition, "must be > 1")

    def check_posture(self, n_arm: int) -> None:
        """Raises ParameterError if a posture is given with the wrong length."""
        if self.posture is not None and len(self.posture) != n_arm:
            raise ParameterError(
                "redundancy.posture", list(self.posture), f"expected {n_arm} numbers, one per arm joint"
            )


#: The former name of :class:`ControllerSettings` (it holds every law's
#: settings, not only the PD gains), kept for one release.
PDGains = ControllerSettings


def dynamically_consistent_inverse(Phi: np.ndarray, M: np.ndarray, damping: float = 0.0):
    """(Phi#, N) for Phi (p, k) and the inertia M (k, k):
    Phi# = M^-1 Phi^T (Phi M^-1 Phi^T + d I)^-1 and N = I - Phi# Phi, with
    d = damping^2 * trace(Phi M^-1 Phi^T) / p (0: the exact inverse, N Phi# = 0
    and Phi N = 0)."""
    Minv_PhiT = np.linalg.solve(M, Phi.T)
    A = Phi @ Minv_PhiT
    if damping:
        A = A + (damping * damping * np.trace(A) / len(A)) * np.eye(len(A))
    Phi_sharp = np.linalg.solve(A, Minv_PhiT.T).T  # A is symmetric
    if not damping:  # one Newton step on Phi Phi# = I: the residual's rounding squares away
        Phi_sharp = Phi_sharp @ (2.0 * np.eye(len(A)) - Phi @ Phi_sharp)
    return Phi_sharp, np.eye(M.shape[0]) - Phi_sharp @ Phi


class DecouplingController:
    """PD (observer None) or PD-DOB decoupling controller, or another law's (``law``).

    Args:
        robot: The controller's nominal model.
        reference: y1 reference, ``reference(t) -> (p, v, a)``; y2 is held at 0.
        outputs: The outputs y; built from ``theta_start`` if None.
        gains: PD gains.
        observer: A disturbance observer, or None for plain PD.
        theta_start: Initial arm angles, where th* is searched from.
        observer_torque: "applied" (default): the observer uses the torque
            that reached the plant; "commanded": the controller's own command
            (wrong under saturation; kept to show why).
        arm_reference: y2d(t) relative to o* in B; default :class:`HoldArm`.
        redundancy: Posture, limits and damping for a redundant arm.
        output: "position" or "pose" (used when ``outputs`` is None).
        qp: A :class:`~mobman_pin.control.torque_qp.TorqueQP` that keeps the torque
            within its bounds and y1's priority over y2 (docs/design.md,
            section 17); None: the decoupling law alone (the paper's).
        law: The control law that computes zeta (an
            :class:`~mobman_pin.control.laws.base.OuterLoop`); None: the one
            ``gains.law`` names (the paper's PD, eq. 18, for "pd"), built
            for ``dt_control``.
        dt_control: The control period [s] a law with memory (``pid``,
            ``super_twisting``) integrates at.

    Attributes:
        damped_samples: Samples at which the damped inverse was used.
        last_qp: The QP's solution at the last sample (None without a QP).
        unsolved_samples: Samples at which a QP stage did not reach its tolerance.
    """

    def __init__(
        self,
        robot: MobileManipulator,
        reference,
        outputs: DecouplingOutputs | None = None,
        gains: ControllerSettings = ControllerSettings(),
        observer: DisturbanceObserver | None = None,
        theta_start=None,
        observer_torque: str = "applied",
        arm_reference: ArmReference | None = None,
        redundancy: Redundancy = Redundancy(),
        output: str = "position",
        qp: TorqueQP | None = None,
        law: OuterLoop | None = None,
        dt_control: float | None = None,
    ):
        self.robot = robot
        self.reference = reference
        if outputs is None:
            if theta_start is None:
                raise ParameterError("theta_start", None, "is needed to find th* when outputs is None")
            outputs = DecouplingOutputs(robot, np.asarray(theta_start, dtype=float), kind=output)
        self.outputs = outputs
        self.arm_reference = HoldArm() if arm_reference is None else arm_reference
        redundancy.check_posture(len(robot.arm_joints))
        self.redundancy = redundancy
        self.posture = outputs.theta_star if redundancy.posture is None else np.array(redundancy.posture)
        lower, upper = arm_limits(robot)
        margin = np.where(np.isfinite(upper - lower), redundancy.limit_margin * (upper - lower), 0.0)
        self._limit_low, self._limit_high = lower + margin, upper - margin  # +-inf where a joint has no limits
        self.damped_samples = 0
        self.kp, self.kd = gains.vectors(outputs.p)
        self.law = gains.control_law(outputs.p, dt_control, robot.k) if law is None else law
        if getattr(self.law, "p", outputs.p) != outputs.p:
            raise ParameterError("law", type(self.law).__name__, f"is built for p = {self.law.p}, not {outputs.p}")
        if type(self.law) is PDLaw:  # the compiled controller computes eq. 18 with these
            self.kp, self.kd = self.law.kp, self.law.kd
        self.observer = observer
        self.observer_torque = choice("observer_torque", observer_torque, ("applied", "commanded"))
        self._data = robot.create_data()  # the controller's own, for M~ and C~
        self._tau = np.zeros(robot.k)  # the torque over the last period, for the observer
        if qp is not None and (qp.k, qp.p, qp.redundant) != (robot.k, outputs.p, not outputs.square):
            raise ParameterError(
                "qp", f"k = {qp.k}, p = {qp.p}", f"expected k = {robot.k}, p = {outputs.p} for these outputs"
            )
        self.qp = qp
        self.last_qp: QPSolution | None = None
        self.unsolved_samples = 0

    def reset(self) -> None:
        """Restart: forget the last torque, the law's, the observer's state and the QP's warm start."""
        self._tau = np.zeros(self.robot.k)
        self.law.reset()
        self.damped_samples = 0
        self.unsolved_samples = 0
        self.last_qp = None
        if self.qp is not None:
            self.qp.reset()
        if self.observer is not None:
            self.observer.reset()

    def desired(self, t: float):
        """(yd, yd', yd'') of all outputs at time t [s]: y1 from the reference,
        y2 from the arm reference (held at 0 by default)."""
        p, v, a = self.reference(t)
        yd, yd_dot, yd_ddot = np.zeros(self.outputs.p), np.zeros(self.outputs.p), np.zeros(self.outputs.p)
        yd[:2], yd_dot[:2], yd_ddot[:2] = p, v, a
        if not isinstance(self.arm_reference, HoldArm):
            yd[2:], yd_dot[2:], yd_ddot[2:] = self.arm_reference(t, self.outputs.p2)
        return yd, yd_dot, yd_ddot

    def posture_acceleration(self, q: np.ndarray, eta: np.ndarray) -> np.ndarray:
        """u0 (k,): a PD toward the posture on the arm joints, plus a push
        back inside the limit margins; zero on the wheels [rad/s^2]."""
        r = self.redundancy
        theta = self.robot.joint_positions(q)[2:]
        arm = r.posture_kp * (self.posture - theta) - r.posture_kd * eta[2:]
        arm += r.limit_gain * (np.maximum(self._limit_low - theta, 0.0) - np.maximum(theta - self._limit_high, 0.0))
        return np.concatenate([np.zeros(2), arm])

    def compute(self, t: float, q: np.ndarray, eta: np.ndarray) -> ControlStep:
        """The torque to hold until the next sample, with the signals behind it."""
        square = self.outputs.square
        out = self.outputs.evaluate(q, eta, check=square)  # a redundant arm is damped instead
        yd, yd_dot, yd_ddot = self.desired(t)
        zeta = self.law.zeta(t, out.y, out.ydot, yd, yd_dot, yd_ddot, self._tau)  # eq. 18 for the paper's PD
        M_nominal, C_nominal = self.robot.mass_and_bias(q, eta, self._data)
        M, C = self.law.torque_model(M_nominal, C_nominal, eta, self._tau)
        posture = None
        if square:
            u = solve_block_diagonal(out.blocks, zeta - out.phidot_eta)  # eqs. 16-17
        else:
            damped = exceeds_condition(out.blocks[1], self.redundancy.singular_condition)
            self.damped_samples += damped
            Phi_sharp, N = dynamically_consistent_inverse(out.Phi, M, self.redundancy.damping if damped else 0.0)
            posture = self.posture_acceleration(q, eta)
            u = Phi_sharp @ (zeta - out.phidot_eta) + N @ posture
        tau = M @ u + C
        d_hat = None
        if self.observer is not None:
            d_hat = self.observer.update(q, eta, M_nominal, C_nominal, self._tau)
            tau -= d_hat
        step = ControlStep(tau=tau, y=out.y, y_des=yd, ee_des=out.end_effector(yd, self.outputs.o_star_z), d_hat=d_hat)
        if self.qp is not None:
            if self.qp.within(tau, self._tau):  # the law's torque is every stage's optimum: no QP to solve
                solution = self.qp.unconstrained(tau, u)
            else:
                disturbance = np.zeros(self.robot.k) if d_hat is None else d_hat
                solution = self.qp.solve(M, C, disturbance, out.Phi, out.phidot_eta, zeta, posture, self._tau)
                self.unsolved_samples += not solution.solved
            self.last_qp = solution
            step.tau, step.qp_active, step.qp_deficit = solution.tau, solution.active, solution.deficit
        self.law.record(out, M_nominal, C_nominal)
        self._tau = step.tau  # replaced by the applied torque when the simulator reports it
        return step

    def __call__(self, t: float, q: np.ndarray, eta: np.ndarray) -> ControlStep:
        """The policy's call: :meth:`compute` (a subclass's own, where it has one)."""
        return self.compute(t, q, eta)

    def core_settings(self) -> dict:
        """This controller's settings for the compiled core
        (:mod:`mobman_pin.compiled.bridge`; :mod:`mobman_pin.sim.engine` decides whether
        it runs there), which starts it from a reset. Its nominal model is
        ``self.robot``."""
        self.desired(0.0)  # an arm reference the outputs cannot follow fails here, as in Python
        r = self.redundancy
        return {
            "outputs": self.outputs.core_settings(),
            "reference": self.reference.core_settings(),
            # backend.components lets only a reference with core_settings reach the core
            "arm_reference": cast(Any, self.arm_reference).core_settings(),
            "kp": self.kp,
            "kd": self.kd,
            "redundancy": {
                "posture_kp": r.posture_kp,
                "posture_kd": r.posture_kd,
                "limit_gain": r.limit_gain,
                "damping": r.damping,
                "singular_condition": r.singular_condition,
                "posture": np.asarray(self.posture, dtype=float),
                "limit_low": self._limit_low,
                "limit_high": self._limit_high,
            },
            "observe_applied": self.observer_torque == "applied",
            "observer": None if self.observer is None else self.observer.core_settings(),
            "law": self.law.core_settings(),
            "qp": None if self.qp is None else self.qp.core_settings(),
        }

    def set_state(self, tau_previous: np.ndarray, damped_samples: int) -> None:
        """Take the state a run of the compiled core ended in: the torque
        [N m] held over the last period and the damped-sample count (the
        observer's own is set by :meth:`DisturbanceObserver.set_state`)."""
        self._tau = np.array(tau_previous, dtype=float)
        self.damped_samples = int(damped_samples)

    def state(self) -> tuple[np.ndarray, int]:
        """(the torque [N m] held over the last period, the damped-sample
        count): what :meth:`set_state` takes (the observer's own is
        :meth:`DisturbanceObserver.state`)."""
        return self._tau.copy(), self.damped_samples

    def observe_applied(self, tau_applied: np.ndarray) -> None:
        """The torque [N m] that reaches the plant over the coming period."""
        if self.observer_torque == "applied":
            self._tau = tau_applied


def solve_block_diagonal(blocks: tuple, rhs: np.ndarray) -> np.ndarray:
    """Phi^-1 rhs for Phi = blockdiag(Phi_v (2x2), Phi_r), eq. 17."""
    Phi_v, Phi_r = blocks
    u = np.empty(len(rhs))
    u[:2] = solve2(Phi_v, rhs[:2])
    u[2:] = solve2(Phi_r, rhs[2:]) if Phi_r.shape == (2, 2) else np.linalg.solve(Phi_r, rhs[2:])
    return u


def solve2(A: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """A^-1 b for a 2x2 A (Cramer's rule; A is known to be well conditioned)."""
    (a11, a12), (a21, a22) = A.tolist()
    b1, b2 = b.tolist()
    det = a11 * a22 - a12 * a21
    return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det
