"""The compiled decoupling controller as a policy of any Python loop.

``compiled_policy(controller)`` gives a :class:`CompiledController`: the
C++ twin of a :class:`~mobman_pin.control.controller.DecouplingController` (eqs.
16-18, PD or PD-DOB with its observer, eqs. 19-24; ``cpp/control.hpp``),
built from the same typed settings the whole compiled loop takes
(:func:`mobman_pin.compiled.bridge.controller_policy`), behind the
:class:`~mobman_pin.control.policy.Policy` interface: ``policy(t, q, eta)`` returns
a :class:`~mobman_pin.control.policy.ControlStep`, with ``reset()`` and
``observe_applied(tau)``. The Python loop of :mod:`mobman_pin.sim.rolling`,
the MuJoCo loop or a user's own loop calls it unchanged, once per control
sample, where it would call the controller.

It exists only for a controller whose every component has a C++ twin by
exact type (:func:`mobman_pin.sim.engine.controller_missing_twin`): a subclass
or a component of the user's own gives None, and :func:`compile_controller`
says why. It starts from the Python controller's state and writes its own
back into the Python controller after every sample (the held torque, the
damped-sample count, the control law's memory, the observer's estimate,
first stage and last term;
``sync=False`` leaves that to an explicit ``write_back()``), so when a run
ends, however it ends, the controller holds the state the compiled one
ended in, as after a compiled run (:func:`mobman_pin.compiled.bridge.write_back`): one
controller run twice gives the same run either way.

The core writes each step into arrays made once; the step handed to the
loop holds copies of them, since a loop may keep what a policy returns.
A state with a NaN or an infinity is refused before the twin sees it
(a SimulationError; nothing is written back), and gains the twin cannot
take are named with their value in :func:`compile_controller`'s reason.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import bridge as core
from ..control.policy import ControlStep
from ..exceptions import ConfigurationError, ParameterError, SimulationError, SingularConfigurationError
from .engine import controller_missing_twin


class CompiledController:
    """The C++ twin of a decoupling controller, called as its policy.

    Build it with :func:`compiled_policy` (or :func:`compile_controller`),
    which refuse a controller without a twin. The controller's settings are
    read once, when it is built: build it again after changing them.

    Attributes:
        controller: The Python controller it stands for.
        sync: Whether the Python controller is given the compiled one's
            state after every sample (else only by :meth:`write_back`).
    """

    def __init__(self, controller, twin, sync: bool = True):
        self.controller, self.sync = controller, sync
        self._twin = twin  # it keeps its C++ nominal model alive
        k, p = twin.k, twin.p
        self._tau, self._y, self._y_des = np.zeros(k), np.zeros(p), np.zeros(p)
        self._d_hat, self._ee_des = np.zeros(k), np.zeros(3)
        self._first_stage, self._previous = np.zeros(k), np.zeros(k)  # the observer's, after a step
        arrays = [self._tau, self._y, self._y_des, self._d_hat, self._ee_des, self._first_stage, self._previous]
        self._qp_active: np.ndarray | None = None
        self._qp_deficit: np.ndarray | None = None
        if controller.qp is not None:  # the torque QP's active bounds and deficits too
            self._qp_active, self._qp_deficit = np.zeros(k), np.zeros(2)
            arrays += [self._qp_active, self._qp_deficit]
        twin.set_outputs(arrays)
        self._observer = controller.observer
        tau_previous, damped_samples = controller.state()
        twin.set_state(tau_previous, damped_samples, None if self._observer is None else self._observer.state())
        self._law = controller.law
        twin.set_law_state(self._law.state())
        self._law_memory = twin.law_state.size > 0  # the law's state, written back after each step
        self._compute = twin.compute

    def __call__(self, t: float, q: np.ndarray, eta: np.ndarray) -> ControlStep:
        """The torque [N m] to hold until the next sample at t [s] from the
        state (or reading) (q, eta), with the signals behind it, as
        :meth:`DecouplingController.compute` returns them.

        Raises:
            SingularConfigurationError: Phi_r is singular (a square arm), as
                the Python controller raises it.
            ConfigurationError: q or eta is not a float array of nq or k entries.
            SimulationError: t, q or eta holds a NaN or an infinity (refused
                before the twin steps: neither it nor the Python controller
                changes state).
        """
        if not _finite_state(t, q, eta):
            raise self._not_finite(t, q, eta)
        try:
            condition = self._compute(t, q, eta)
        except (TypeError, ValueError) as exc:
            raise self._bad_state(q, eta) from exc
        if condition:
            theta = self.controller.robot.joint_positions(np.asarray(q, dtype=float))[2:]
            raise SingularConfigurationError("Phi_r", float(condition), f"arm angles {np.round(theta, 6)}")
        observer = self._observer
        step = ControlStep(
            tau=self._tau.copy(),
            y=self._y.copy(),
            y_des=self._y_des.copy(),
            ee_des=self._ee_des.copy(),
            d_hat=None if observer is None else self._d_hat.copy(),
        )
        if self._qp_active is not None and self._qp_deficit is not None:
            step.qp_active, step.qp_deficit = self._qp_active.copy(), self._qp_deficit.copy()
        if self.sync:  # the state a step leaves, from the arrays the twin wrote
            self.controller.set_state(step.tau, self._twin.damped_samples)
            if self._qp_active is not None:
                self.controller.unsolved_samples = self._twin.unsolved_samples
            if observer is not None:
                observer.set_state(step.d_hat, self._first_stage, self._previous)
            if self._law_memory:
                self._law.set_state(self._twin.law_state)
        return step

    compute = __call__

    def observe_applied(self, tau_applied: np.ndarray) -> None:
        """The torque [N m] that reaches the plant over the coming period
        (kept for the observer when the controller's observer_torque is "applied")."""
        try:
            self._twin.observe_applied(tau_applied)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"the applied torque must be a float array of {self._twin.k} entries: got {_shape(tau_applied)}"
            ) from exc
        if self.sync:
            self.controller.observe_applied(tau_applied)

    def reset(self) -> None:
        """Restart both: no torque held, no damped sample, the observer's past forgotten."""
        self._twin.reset()
        self.controller.reset()

    def write_back(self) -> None:
        """Leave the Python controller and its observer in the compiled
        one's state (done after every sample unless ``sync`` is off)."""
        twin = self._twin
        self.controller.set_state(np.asarray(twin.tau_previous), twin.damped_samples)
        self._law.set_state(np.asarray(twin.law_state))
        if self._qp_active is not None:
            self.controller.unsolved_samples = twin.unsolved_samples
        if self._observer is not None:
            estimate, first_stage, previous, has_previous = twin.observer_state
            self._observer.set_state(estimate, first_stage, previous if has_previous else None)

    def _not_finite(self, t, q, eta) -> SimulationError:
        """The error of a state with a NaN or an infinity."""
        bad = [name for name, value in (("q", q), ("eta", eta)) if not _finite(value)] or ["t"]
        return SimulationError(
            f"the compiled controller refuses a non-finite {' and '.join(bad)} at t = {t:.6g} s "
            f"(q = {np.asarray(q).tolist()}, eta = {np.asarray(eta).tolist()}); its state is unchanged",
            t,
            bad[0],
        )

    def _bad_state(self, q, eta) -> ConfigurationError:
        """The error of a state the twin refused."""
        twin = self._twin
        return ConfigurationError(
            f"the compiled controller takes q and eta as float arrays of {twin.nq} and {twin.k} entries: "
            f"got q {_shape(q)}, eta {_shape(eta)}"
        )


def _finite_state(t, q, eta) -> bool:
    """Whether t, q and eta hold no NaN or infinity (what is not a float, or
    a float array, counts as finite here: the twin's own check refuses it)."""
    if type(q) is np.ndarray and type(eta) is np.ndarray and q.dtype == eta.dtype == np.float64:
        if math.isfinite(sum(q.ravel().tolist()) + sum(eta.ravel().tolist())):  # the common path: one sum
            return not isinstance(t, float) or math.isfinite(t)
    return _finite(q) and _finite(eta) and (not isinstance(t, float) or math.isfinite(t))


def _finite(value) -> bool:
    """Whether a float array holds no NaN or infinity (one sum on the common
    path); True for anything else, which the twin's own check refuses."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64:  # a sum of Python floats: a numpy one costs more
        return math.isfinite(sum(value.ravel().tolist())) or bool(np.all(np.isfinite(value)))
    return True


def gains_reason(controller) -> str:
    """Why the twin cannot take the controller's gains kp and kd, in one line
    naming the gain and its value, or "": each must be a float array of one
    finite gain per output (p entries), as the controller makes them."""
    p = controller.outputs.p
    for name in ("kp", "kd"):
        gain = getattr(controller, name)
        if not (
            isinstance(gain, np.ndarray)
            and gain.dtype == np.float64
            and gain.shape == (p,)
            and bool(np.all(np.isfinite(gain)))
        ):
            value = gain.tolist() if isinstance(gain, np.ndarray) else gain
            return str(
                ParameterError(f"controller.{name}", value, f"the compiled twin takes {p} finite gains, one per output")
            )
    return ""


def _shape(value) -> str:
    """A value's shape and dtype, or its type, for an error message."""
    if isinstance(value, np.ndarray):
        return f"of shape {value.shape} and dtype {value.dtype}"
    return f"a {type(value).__name__}"


def compile_controller(controller, sync: bool = True) -> tuple[CompiledController | None, str]:
    """(the compiled twin of ``controller`` as a policy, "") or (None, why
    there is none, in one line): the core is not usable, the controller or
    one of its components has no twin by exact type, its gains are not one
    finite number per output (:func:`gains_reason`), the core cannot
    represent its nominal model, or it refuses its settings. ``sync``: see
    :class:`CompiledController`."""
    why = core.unavailable_reason()
    if why:
        return None, f"the compiled core is not usable ({why})"
    why = controller_missing_twin(controller) or gains_reason(controller)
    if why:
        return None, why
    nominal = core.robot(controller.robot)
    if isinstance(nominal, str):
        return None, f"the compiled core cannot represent the nominal model: {nominal}"
    try:
        twin = core.controller_policy(nominal, core.reduction(controller.robot), controller.core_settings())
    except ValueError as exc:
        return None, f"the compiled core refused the settings of {type(controller).__name__}: {exc}"
    return CompiledController(controller, twin, sync), ""


def compiled_policy(controller, sync: bool = True) -> CompiledController | None:
    """The compiled twin of a decoupling controller as a policy of any
    Python loop, or None where there is none (:func:`compile_controller`
    says why): ``policy = compiled_policy(controller) or controller``.
    With ``sync`` off, the loop calls the policy's ``write_back()`` when
    its run ends (a few microseconds less per sample)."""
    return compile_controller(controller, sync)[0]
