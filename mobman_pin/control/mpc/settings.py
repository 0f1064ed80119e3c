"""The model-predictive controller's settings (``[controller.mpc]``), validated.

One record, :class:`MPCSettings`, that a scenario's ``[controller.mpc]``
table builds (``controller.allocation = "mpc"``) and the controller of
:mod:`mobman_pin.control.mpc.policy` reads. It imports neither crocoddyl nor
mim-solvers, so a scenario is checked (and refused with a clear message) on
an installation without the ``[mpc]`` extra. docs/design.md, section 22, has
the formulation these numbers enter.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ...common.validation import choice, number
from ...exceptions import MobmanError, ParameterError

#: The extra that installs crocoddyl and mim-solvers: ``pip install 'mobman_pin[mpc]'``.
MPC_EXTRA = "mpc"

#: ``controller.allocation`` of model-predictive control.
MPC_ALLOCATION = "mpc"

#: What the 1 kHz loop applies between two solutions: the plan's torque plus
#: the solver's feedback gains on the state's deviation from the plan
#: ("feedback"), or the plan tracked by the decoupling law ("decoupling").
BETWEEN_UPDATES = ("feedback", "decoupling")

#: The longest horizon [s] a scenario may ask (20 s: the solver's problem grows with it).
MAX_HORIZON: float = 20.0

#: The most nodes a horizon may have (horizon / node_dt).
MAX_NODES: int = 400


@dataclass(frozen=True)
class MPCSettings:
    """The receding-horizon optimal-control problem and its loop.

    Every running cost is integrated over a node, i.e. multiplied by
    ``node_dt``, so each weight is per second of horizon; the terminal cost
    is not. Residuals are in SI units (m, rad, rad/s, N m).

    Attributes:
        horizon: Length of the planning horizon [s] (>= node_dt, <= 20 s).
        node_dt: Length of one node, the symplectic Euler step of the plan [s].
        update_rate: How often the plan is solved again [Hz]; at most one
            solution per control period.
        tracking: Weight of the outputs' tracking error ||y - y_d||^2
            [1/(m^2 s)], y the platform point y1 (2 rows) and the end
            effector y2 (its position rows), as the decoupling law's outputs.
        tracking_terminal: Weight of the same error at the horizon's end [1/m^2].
        velocity: Weight of ||eta||^2 [s/rad^2], damping of the plan.
        velocity_terminal: Weight of ||eta||^2 at the horizon's end [s^2/rad^2].
        torque: Weight of ||tau - tau_g||^2 [1/(N^2 m^2 s)], tau_g the
            torque that holds the measured state against gravity.
        torque_difference: Weight of ||tau - tau_prev||^2 [1/(N^2 m^2 s)],
            tau_prev the previous solution's torque at the same time (the
            torque held now at the first node): a torque-difference
            regularisation between consecutive solutions.
        posture: Weight of a redundant arm's joints' distance to the posture
            (th* by default) [1/(rad^2 s)]; 0 on a non-redundant arm.
        ground_friction: The ground's friction coefficient mu [-] of each
            wheel's traction cone; None: the plant's ``plant.ground_friction``
            (the MuJoCo default 1 when unset).
        tip_margin: The smallest normal load any support may carry [N] (> 0
            keeps every support on the ground, the centre of pressure inside
            the support polygon).
        friction_share: The share of mu the plan's traction cones allow
            (0 < share <= 1): the plan's optimum lies on its constraints, and
            the loop between two solutions, the discretisation and a model
            error move the plant off the plan; the margin keeps the plant
            within mu itself.
        velocity_share: The share of each URDF velocity limit the plan
            allows (0 < share <= 1), for the same reason.
        iterations: Most SQP iterations per solution (mim-solvers' CSQP),
            warm-started from the previous one.
        start_iterations: Most SQP iterations of a run's first solution
            (from the start held, no previous solution to start from).
        qp_iterations: Most ADMM iterations of CSQP's QP per SQP iteration.
        constraints: Solve with the constraints (CSQP); False solves the
            unconstrained problem (the same costs) with CSQP's DDP pass.
        guard: Project each control sample's torque onto the torque box,
            the traction cones and the tip margin at the measured state
            (:mod:`mobman_pin.control.mpc.guard`); needs ``constraints``.
        between_updates: One of :data:`BETWEEN_UPDATES`.
    """

    horizon: float = 1.0
    node_dt: float = 0.05
    update_rate: float = 20.0
    tracking: float = 5.0e2
    tracking_terminal: float = 5.0e1
    velocity: float = 1.0e-2
    velocity_terminal: float = 0.0
    torque: float = 1.0e-3
    torque_difference: float = 1.0e-2
    posture: float = 1.0
    ground_friction: float | None = None
    tip_margin: float = 8.0
    friction_share: float = 0.7
    velocity_share: float = 0.95
    iterations: int = 4
    start_iterations: int = 50
    qp_iterations: int = 1000
    constraints: bool = True
    guard: bool = True
    between_updates: str = BETWEEN_UPDATES[0]

    def __post_init__(self):
        key = "controller.mpc."
        for name in ("horizon", "node_dt", "update_rate"):
            object.__setattr__(self, name, number(key + name, getattr(self, name), positive=True))
        for name in ("tracking", "tracking_terminal", "velocity", "velocity_terminal", "torque", "posture"):
            object.__setattr__(self, name, number(key + name, getattr(self, name), nonnegative=True))
        diff = number(key + "torque_difference", self.torque_difference, nonnegative=True)
        object.__setattr__(self, "torque_difference", diff)
        if self.ground_friction is not None:
            mu = number(key + "ground_friction", self.ground_friction, positive=True)
            object.__setattr__(self, "ground_friction", mu)
        object.__setattr__(self, "tip_margin", number(key + "tip_margin", self.tip_margin, nonnegative=True))
        for name in ("friction_share", "velocity_share"):
            share = number(key + name, getattr(self, name), positive=True)
            if share > 1.0:
                raise ParameterError(key + name, share, "must be in (0, 1]")
            object.__setattr__(self, name, share)
        for name in ("iterations", "start_iterations", "qp_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ParameterError(key + name, value, "must be a whole number >= 1")
        for name in ("constraints", "guard"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(key + name, getattr(self, name), "must be true or false")
        choice(key + "between_updates", self.between_updates, BETWEEN_UPDATES)
        if self.horizon > MAX_HORIZON:
            raise ParameterError(key + "horizon", self.horizon, f"must be at most {MAX_HORIZON:g} s")
        if self.node_dt > self.horizon:
            raise ParameterError(key + "node_dt", self.node_dt, f"must be at most the horizon ({self.horizon:g} s)")
        if self.nodes > MAX_NODES:
            raise ParameterError(
                key + "horizon", self.horizon, f"gives {self.nodes} nodes of {self.node_dt:g} s; at most {MAX_NODES}"
            )
        if self.tracking + self.tracking_terminal == 0.0:
            raise ParameterError(key + "tracking", self.tracking, "and tracking_terminal cannot both be 0")

    @property
    def nodes(self) -> int:
        """Running nodes of the horizon: round(horizon / node_dt), at least 1."""
        return max(1, int(round(self.horizon / self.node_dt)))

    def update_period(self, dt_control: float) -> int:
        """Control samples [-] between two solutions at the control period
        ``dt_control`` [s]: 1 / (update_rate dt_control), a whole number.

        Raises:
            ParameterError: The update rate is above the control rate, does
                not divide it into whole periods (the rate that ran would not
                be the one recorded), or solves less often than the horizon.
        """
        ratio = 1.0 / (self.update_rate * dt_control)
        samples = int(round(ratio))
        if samples < 1 or abs(ratio - samples) > 1e-9 * ratio:
            raise ParameterError(
                "controller.mpc.update_rate",
                self.update_rate,
                f"must divide the control rate {1.0 / dt_control:g} Hz (dt_control = {dt_control:g} s) into whole "
                f"periods: a plan is solved at a control sample, every 1 / (update_rate dt_control) = {ratio:.6g} "
                "of them",
            )
        if samples * dt_control > self.horizon + 1e-12:
            raise ParameterError(
                "controller.mpc.update_rate",
                self.update_rate,
                f"solves every {samples * dt_control:g} s, longer than the horizon ({self.horizon:g} s)",
            )
        return samples

    @classmethod
    def from_table(cls, table: Any) -> "MPCSettings":
        """The settings of a ``[controller.mpc]`` table (a dict), or an
        MPCSettings as is; ParameterError naming an unknown key."""
        if isinstance(table, cls):
            return table
        if not isinstance(table, dict):
            raise ParameterError("controller.mpc", table, "must be a table of settings")
        allowed = [f.name for f in fields(cls)]
        for name in table:
            if name not in allowed:
                raise ParameterError(f"controller.mpc.{name}", table[name], f"is no setting; allowed: {allowed}")
        return cls(**table)

    def as_table(self) -> dict:
        """The settings as a ``[controller.mpc]`` table (None values left out)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


def require_solvers() -> tuple[Any, Any]:
    """(crocoddyl, mim_solvers), imported.

    Raises:
        MobmanError: Either is not installed; the message names the extra.
    """
    try:
        import crocoddyl
        import mim_solvers
    except ImportError as exc:
        raise MobmanError(
            f"controller.allocation = 'mpc' needs crocoddyl and mim-solvers ({exc.name} is not installed): "
            f"pip install 'mobman_pin[{MPC_EXTRA}]'"
        ) from None
    return crocoddyl, mim_solvers
