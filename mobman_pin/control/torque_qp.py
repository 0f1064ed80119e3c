"""The torque-limited decoupling QP (docs/design.md, section 17).

The decoupling law (eqs. 16-17 with computed torque) finds one torque vector
and the actuators then clip each joint on its own, which mixes the outputs'
errors. This QP keeps the law's model and puts the torque limits inside it.
The model M~ etadot + C~ - d_hat = tau fixes the acceleration of a torque,

    etadot = M~^-1 (tau + d_hat - C~)        [rad/s^2]

so the decision variable is tau [N m] alone (k of them), within its box

    lo <= tau <= hi,   lo = max(tau_min, tau_prev - r T),  hi = min(tau_max, tau_prev + r T)

(r: the optional torque-rate bound [N m/s], T the control period, tau_prev
the torque held over the last period), and the outputs' accelerations
Phi_i etadot + Phidot_i eta should be zeta_i (eq. 18; y1: the platform
output's rows, y2: the arm's). With J_i = Phi_i M~^-1 the output error is
affine in tau, e_i = J_i tau + r_i. The priority of y1 over y2 is strict,
by a lexicographic solve:

    stage 1:  min ||W1 e_1||^2                               -> a1* = J_1 tau
    stage 2:  min ||W2 e_2||^2   s.t. J_1 tau = a1*          -> a2* = J_2 tau
    stage 3 (redundant arm only):
              min (etadot - u0)^T M~ (etadot - u0)   s.t. J tau = (a1*, a2*)

with W = diag(weights) and u0 the posture acceleration. When no bound is
active, stage 3's minimiser is etadot = Phi# (zeta - h) + N u0 (Phi# the
dynamically consistent inverse): the decoupling law itself. Each stage first
holds the joints its last solution held at a bound and solves the rest's KKT
system, kept only if the stage's KKT conditions hold to rounding (an
active-set warm start, ~95 % of the shipped runs' stages); otherwise it is
one dense proxsuite QP, warm-started from its previous solution (docs/
design.md, section 17, has the solver's settings and their reasons).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import MobmanError, ParameterError

#: The extra that installs proxsuite: ``pip install 'mobman_pin[qp]'``.
QP_EXTRA = "qp"

#: The allocations (``controller.allocation``) that map a law's output
#: accelerations to torques: the paper's decoupling law, or the
#: torque-limited QP around it.
ALLOCATIONS = ("decoupling", "qp")

#: ``controller.tau_rate = "lag"``: the rate bound from the actuators' lag.
RATE_FROM_LAG = "lag"

#: proxsuite's absolute tolerance on the KKT residual of each stage.
QP_TOLERANCE = 1e-9

#: proxsuite's primal and dual infeasibility thresholds (see TorqueQP._new_qp).
INFEASIBILITY_TOLERANCE = 1e-12

#: proxsuite's outer and inner iterations a stage may take before its sample counts as unsolved.
QP_MAX_ITERATIONS = 200
QP_MAX_INNER_ITERATIONS = 200

#: The outer iterations of a stage's second try, from a fresh start.
RETRY_ITERATIONS = 1000

#: Rows of y1 (the platform output, eq. 12).
Y1_ROWS = 2

#: The primal and dual residuals under which a stage proxsuite stopped at its
#: iteration limit is still used (it is counted as unsolved): within them
#: the torque is within its box, the earlier stages' targets are held and
#: the stage's optimality is met to that residual, where falling back to the
#: previous stage's torque would jump, and which of two near-equal runs
#: falls back would split them.
USABLE_RESIDUAL = 1e-6

#: A torque within this of a bound [N m] (relative to 1 + |bound|) counts as holding it.
ACTIVE_TOLERANCE = 1e-7

#: The active-set warm start's proximal term on the free joints' block of a
#: stage's Hessian, relative to its largest diagonal entry [-]: it makes the
#: KKT system regular where the stage's torque is not unique (its output's
#: acceleration always is); ACTIVE_SET_STEPS proximal steps take its bias
#: away, and the KKT test, to ACTIVE_SET_TOLERANCE relative to the stage's
#: scale (rounding, not the solver's 1e-9), accepts the result or not.
ACTIVE_SET_REGULARIZATION = 1e-10
ACTIVE_SET_STEPS = 3
ACTIVE_SET_TOLERANCE = 1e-12


def proxsuite_module():
    """The proxsuite package, or MobmanError naming the extra that installs it."""
    try:
        import proxsuite
    except ImportError as exc:
        raise MobmanError(
            f"controller.allocation = 'qp' needs proxsuite ({exc}): pip install 'mobman_pin[{QP_EXTRA}]'"
        ) from None
    return proxsuite


def check_bounds(tau_min: np.ndarray, tau_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(tau_min, tau_max) as float arrays [N m] (+-inf: no bound), or
    ParameterError naming the first joint whose lower bound exceeds its upper."""
    lo, hi = np.array(tau_min, dtype=float), np.array(tau_max, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ParameterError("controller.tau_min", lo.tolist(), f"expected as many numbers as tau_max ({hi.size})")
    for name, values in (("controller.tau_min", lo), ("controller.tau_max", hi)):
        if np.isnan(values).any():
            raise ParameterError(name, values.tolist(), "bounds must be numbers (+-inf: no bound, in Python)")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = int(bad[0])
        raise ParameterError(
            "controller.tau_min", lo.tolist(), f"must be <= tau_max at every joint (joint {j}: {lo[j]:g} > {hi[j]:g})"
        )
    return lo, hi


#: The range of an output's weight [-]: a stage's objective is squared in
#: it, so a weight w scales the Hessian by w^2, and the solver's absolute
#: tolerance (1e-9) resolves the solution only while the weights stay within
#: a few decades of one: on the physical robot at its 4 N m limits, 40
#: states with alternating weights 10^(+-k), the Python and the compiled QP
#: (each proxsuite to that tolerance) agree to 2e-10 N m at k = 1, 1.8e-8 at
#: k = 2, 3.9e-6 at k = 3 and differ by 3 N m at k = 4 (two different
#: torques, each optimal to the tolerance; tests/test_per_call_parity.py).
#: Weights of 1e-50 ran with tau = 0 throughout, 1e200 overflowed to NaN.
WEIGHT_RANGE: tuple[float, float] = (1e-2, 1e2)


def check_weights(weights, p: int) -> np.ndarray:
    """The outputs' weights (p,) [-], one per output row (one number: all
    rows), each within :data:`WEIGHT_RANGE`, or ParameterError
    ``controller.weights``."""
    values = np.atleast_1d(np.array(weights, dtype=float))
    if values.size == 1:
        values = np.full(p, values[0])
    if values.ndim != 1 or values.size != p:
        raise ParameterError("controller.weights", values.tolist(), f"expected 1 or {p} numbers, one per output row")
    if not np.isfinite(values).all() or not (values > 0).all():
        raise ParameterError("controller.weights", values.tolist(), "every weight must be a finite number > 0")
    low, high = WEIGHT_RANGE
    if values.min() < low or values.max() > high:
        raise ParameterError(
            "controller.weights",
            values.tolist(),
            f"each weight must lie in [{low:g}, {high:g}] (the solver's tolerance)",
        )
    return values


def check_rate(rate, dt: float | None, k: int) -> np.ndarray:
    """The largest torque change per sample (k,) [N m], rate * dt, inf where
    a joint has no rate bound (None: none has), or ParameterError
    ``controller.tau_rate`` (a rate <= 0, NaN, a wrong length, no period)."""
    if rate is None:
        return np.full(k, np.inf)
    values = np.atleast_1d(np.array(rate, dtype=float))
    if values.size == 1:
        values = np.full(k, values[0])
    if values.ndim != 1 or values.size != k:
        raise ParameterError("controller.tau_rate", values.tolist(), f"expected 1 or {k} numbers, one per joint")
    if np.isnan(values).any() or not (values > 0).all():
        raise ParameterError("controller.tau_rate", values.tolist(), "every rate must be > 0 [N m/s] (inf: none)")
    if dt is None or not np.isfinite(dt) or dt <= 0:
        raise ParameterError("dt", dt, "a torque-rate bound needs the control period > 0 [s]")
    return values * float(dt)


def at_bounds(tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(at its upper bound, at its lower) per joint of a torque (k,) [N m]:
    within :data:`ACTIVE_TOLERANCE` (1 + |bound|) of a finite bound of the
    box (lo, hi) (k,) (an infinite one is never held)."""
    finite_hi, finite_lo = np.where(np.isfinite(hi), hi, 0.0), np.where(np.isfinite(lo), lo, 0.0)
    upper = tau >= hi - ACTIVE_TOLERANCE * (1.0 + np.abs(finite_hi))
    lower = tau <= lo + ACTIVE_TOLERANCE * (1.0 + np.abs(finite_lo))
    return upper, lower


@dataclass
class QPSolution:
    """One sample of the QP.

    Attributes:
        tau: Torques (k,) [N m], within the bounds.
        etadot: The model's acceleration (k,) [rad/s^2] under tau.
        active: Per joint, -1 at its lower bound, +1 at its upper, 0 free.
        deficit: ||Phi_i etadot + Phidot_i eta - zeta_i|| for y1 and y2
            (2,) [m/s^2, and rad/s^2 for a pose's rows]: what the torque
            limits took from each output's commanded acceleration.
        iterations: proxsuite's iterations over the stages (0: the
            decoupling law was within the bounds, no QP solved).
        solved: Whether every stage reached the tolerance.
    """

    tau: np.ndarray
    etadot: np.ndarray
    active: np.ndarray
    deficit: np.ndarray
    iterations: int
    solved: bool


class TorqueQP:
    """The lexicographic torque-limited QP for k joints and p output rows.

    Args:
        tau_min, tau_max: Bounds (k,) [N m]; +-inf where a joint has none.
        p: Output rows (y1's two and y2's).
        weights: Per output row (p,) [-], > 0.
        redundant: Whether Phi has more columns than rows (adds stage 3).
        warm_start: Start each stage from its previous sample's solution.
        tolerance: proxsuite's eps_abs.
        rate: The torque-rate bound (k,) [N m/s], > 0, inf where a joint has
            none; None: no rate bound. The box of a sample is then within
            rate * dt of the torque held over the last period.
        dt: The control period [s] (needed with ``rate``).
    """

    def __init__(
        self,
        tau_min,
        tau_max,
        p: int,
        weights=1.0,
        redundant: bool = False,
        warm_start: bool = True,
        tolerance: float = QP_TOLERANCE,
        rate=None,
        dt: float | None = None,
    ):
        self.tau_min, self.tau_max = check_bounds(tau_min, tau_max)
        self.k = len(self.tau_min)
        if not Y1_ROWS < p <= self.k:
            raise ParameterError("outputs", p, f"expected between {Y1_ROWS + 1} and k = {self.k} output rows")
        self.p = p
        self.weights = check_weights(weights, p)
        self.redundant = bool(redundant)
        self.warm_start = bool(warm_start)
        self.tolerance = float(tolerance)
        self.rate_step = check_rate(rate, dt, self.k)
        self.bounded = np.flatnonzero(
            np.isfinite(self.tau_min) | np.isfinite(self.tau_max) | np.isfinite(self.rate_step)
        )
        self._proxsuite = proxsuite_module()
        self._C = np.zeros((len(self.bounded), self.k))
        self._C[np.arange(len(self.bounded)), self.bounded] = 1.0
        self.reset()

    def _equalities(self) -> list[int]:
        """Each stage's equality rows: none, y1's, then y1's and y2's."""
        return [0, Y1_ROWS] + ([self.p] if self.redundant else [])

    def _new_qp(self, n: int, n_eq: int):
        dense = self._proxsuite.proxqp.dense
        qp = dense.QP(n, n_eq, len(self.bounded))
        qp.settings.eps_abs = self.tolerance
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = QP_MAX_ITERATIONS
        qp.settings.max_iter_in = QP_MAX_INNER_ITERATIONS
        # every stage is feasible by construction (tau is free within its box; a
        # later stage's targets are an earlier one's solution), but on a thin
        # feasible set (y1 saturated) proxsuite's default 1e-4 would call it
        # infeasible: its infeasibility checks are kept out of the way
        qp.settings.eps_primal_inf = INFEASIBILITY_TOLERANCE
        qp.settings.eps_dual_inf = INFEASIBILITY_TOLERANCE
        guess = self._proxsuite.proxqp.InitialGuess
        qp.settings.initial_guess = (
            guess.WARM_START_WITH_PREVIOUS_RESULT if self.warm_start else guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        )
        return qp

    def reset(self) -> None:
        """Forget the previous solutions: the next solve starts cold."""
        rows = self._equalities()
        self._stages = [self._new_qp(self.k, n_eq) for n_eq in rows]
        self._started = [False] * len(rows)
        self._guess: list[np.ndarray | None] = [None] * len(rows)  # each stage's last active set

    def core_settings(self) -> dict:
        """This QP for its compiled twin (:func:`mobman_pin.compiled.bridge.torque_qp`), from a reset."""
        return {
            "tau_min": self.tau_min,
            "tau_max": self.tau_max,
            "rate_step": self.rate_step,
            "weights": self.weights,
            "p": self.p,
            "redundant": self.redundant,
            "warm_start": self.warm_start,
            "tolerance": self.tolerance,
            "infeasibility": INFEASIBILITY_TOLERANCE,
            "max_iterations": QP_MAX_ITERATIONS,
            "max_inner_iterations": QP_MAX_INNER_ITERATIONS,
            "retry_iterations": RETRY_ITERATIONS,
            "active_tolerance": ACTIVE_TOLERANCE,
        }

    def box(self, tau_previous: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (k,) [N m] of one sample: the bounds, narrowed to within
        the rate step of ``tau_previous`` (the torque held over the last
        period) when a rate bound is set, and always within the bounds (a
        previous torque outside them gives the bound nearest it)."""
        if tau_previous is None or not np.isfinite(self.rate_step).any():
            return self.tau_min, self.tau_max
        previous = np.asarray(tau_previous, dtype=float)
        lo = np.clip(previous - self.rate_step, self.tau_min, self.tau_max)
        hi = np.clip(previous + self.rate_step, self.tau_min, self.tau_max)
        return lo, hi

    def within(self, tau: np.ndarray, tau_previous: np.ndarray | None = None) -> bool:
        """Whether a torque (k,) [N m] lies within the sample's box (:meth:`box`)."""
        lo, hi = self.box(tau_previous)
        return bool(np.all(tau >= lo) and np.all(tau <= hi))

    def unconstrained(self, tau: np.ndarray, etadot: np.ndarray) -> QPSolution:
        """The solution when the decoupling law's torque is within the bounds:
        that torque itself (every stage's optimum, with no bound active)."""
        return QPSolution(tau, etadot, np.zeros(self.k), np.zeros(2), 0, True)

    def not_finite(self) -> QPSolution:
        """The solution of a sample whose inputs are not finite (or whose M~
        is singular): NaN torques, which stop the run where they are applied
        (a diverging run), and no stage's warm start changed."""
        nan = np.full(self.k, np.nan)
        return QPSolution(nan, nan.copy(), np.zeros(self.k), np.full(2, np.nan), 0, False)

    def _run(self, stage: int, H, g, A, b, lo, hi) -> tuple[np.ndarray, int, bool, bool]:
        """A stage's (torque, proxsuite's iterations, solved to the
        tolerance, usable): from the last sample's active set where it
        passes the KKT test, else proxsuite's."""
        x = self._from_active_set(stage, H, g, A, b, lo, hi) if self.warm_start else None
        iterations, solved, usable = 0, True, True
        if x is None:
            x, iterations, solved, usable = self._proxsuite_run(stage, H, g, A, b, lo, hi)
        upper, lower = at_bounds(np.clip(x, lo, hi), lo, hi)
        self._guess[stage] = np.where(upper, 1.0, np.where(lower, -1.0, 0.0)) if usable else None
        return x, iterations, solved, usable

    def _from_active_set(self, stage: int, H, g, A, b, lo, hi) -> np.ndarray | None:
        """The stage's optimum with the joints its last solution held at a
        bound held at that bound again and the rest free: the equality-
        constrained QP's KKT system, solved, then accepted only if the KKT
        conditions of the whole stage hold to the solver's tolerance (the
        free joints within their box, each held joint's multiplier of the
        right sign); None otherwise, or without a last active set."""
        guess = self._guess[stage]
        if guess is None:
            return None
        held, free = guess != 0, guess == 0
        x = np.where(guess > 0, hi, np.where(guess < 0, lo, 0.0))
        n_free, n_eq = int(free.sum()), 0 if A is None else len(A)
        K = np.zeros((n_free + n_eq, n_free + n_eq))
        H_free = H[np.ix_(free, free)]
        scale = max(float(np.abs(np.diag(H_free)).max(initial=0.0)), 1.0)
        K[:n_free, :n_free] = H_free + ACTIVE_SET_REGULARIZATION * scale * np.eye(n_free)
        rhs = np.empty(n_free + n_eq)
        rhs[:n_free] = -(g[free] + H[np.ix_(free, held)] @ x[held])
        if n_eq:
            K[:n_free, n_free:] = A[:, free].T
            K[n_free:, :n_free] = A[:, free]
            rhs[n_free:] = b - A[:, held] @ x[held]
        try:
            solution = np.linalg.solve(K, rhs)
            for _ in range(ACTIVE_SET_STEPS):  # proximal steps: min f + rho/2 ||x - x_i||^2 from x_i
                shifted = rhs.copy()
                shifted[:n_free] += ACTIVE_SET_REGULARIZATION * scale * solution[:n_free]
                solution = np.linalg.solve(K, shifted)
        except np.linalg.LinAlgError:
            return None
        if not np.isfinite(solution).all():
            return None
        x[free] = solution[:n_free]
        gradient = H @ x + g
        if n_eq:
            gradient += A.T @ solution[n_free:]
        dual = ACTIVE_SET_TOLERANCE * (1.0 + np.abs(H @ x).max() + np.abs(g).max())
        primal = ACTIVE_SET_TOLERANCE * (1.0 + np.abs(x).max())
        if (
            np.abs(gradient[free]).max(initial=0.0) > dual
            or (gradient[guess > 0] > dual).any()  # at an upper bound the multiplier -gradient is >= 0
            or (gradient[guess < 0] < -dual).any()
            or (x[free] < lo[free] - primal).any()
            or (x[free] > hi[free] + primal).any()
            or (n_eq and np.abs(A @ x - b).max() > primal * (1.0 + np.abs(b).max()))
        ):
            return None
        return x

    def _proxsuite_run(self, stage: int, H, g, A, b, lo, hi) -> tuple[np.ndarray, int, bool, bool]:
        """proxsuite on one stage, warm-started from its last solution; if
        that misses the tolerance, once more from a fresh start (a warm start
        on a box that moved, the rate bound's, can stall at the tolerance)."""
        qp = self._stages[stage]
        lower, upper = lo[self.bounded], hi[self.bounded]  # A, b: None for the first stage
        if self._started[stage]:
            qp.update(H, g, A, b, self._C, lower, upper)
        else:
            qp.init(H, g, A, b, self._C, lower, upper)
            self._started[stage] = True
        qp.solve()
        x, iterations, solved, usable = self._outcome(qp)
        if not solved and self.warm_start:
            guess = self._proxsuite.proxqp.InitialGuess
            qp.settings.initial_guess = guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            qp.settings.max_iter = RETRY_ITERATIONS
            qp.init(H, g, A, b, self._C, lower, upper)
            qp.solve()
            qp.settings.initial_guess = guess.WARM_START_WITH_PREVIOUS_RESULT
            qp.settings.max_iter = QP_MAX_ITERATIONS
            x, more, solved, usable = self._outcome(qp)
            iterations += more
        return x, iterations, solved, usable

    def _outcome(self, qp) -> tuple[np.ndarray, int, bool, bool]:
        """(x, iterations, solved to the tolerance, usable: solved, or
        stopped at the iteration limit with its primal and dual residuals
        within :data:`USABLE_RESIDUAL`)."""
        info, status = qp.results.info, self._proxsuite.proxqp.QPSolverOutput
        solved = bool(info.status == status.PROXQP_SOLVED)
        x = np.array(qp.results.x)
        near = max(float(info.pri_res), float(info.dua_res)) <= USABLE_RESIDUAL
        stopped = info.status == status.PROXQP_MAX_ITER_REACHED  # not an infeasibility verdict: its x is garbage
        usable = solved or (bool(stopped) and bool(np.isfinite(x).all()) and near)
        return x, int(info.iter), solved, usable

    def solve(self, M, C, d_hat, Phi, phidot_eta, zeta, posture=None, tau_previous=None) -> QPSolution:
        """Solve the stages at one sample.

        Args:
            M, C: The nominal M~ (k, k) and C~ (k,) [N m] at this state.
            d_hat: The observer's estimate (k,) [N m] (zeros without one).
            Phi, phidot_eta: The outputs' Jacobian (p, k) and drift (p,).
            zeta: The commanded output accelerations (p,) (eq. 18).
            posture: u0 (k,) [rad/s^2] of a redundant arm (stage 3).
            tau_previous: The torque held over the last period (k,) [N m],
                read with a rate bound only.
        """
        k, p1 = self.k, Y1_ROWS
        inputs = (M, C, d_hat, Phi, phidot_eta, zeta) + tuple(v for v in (posture, tau_previous) if v is not None)
        if not all(np.isfinite(v).all() for v in inputs):  # a diverging run: no solve, no warm start touched
            return self.not_finite()
        lo, hi = self.box(tau_previous)
        try:
            M_inv = np.linalg.inv(M)
        except np.linalg.LinAlgError:
            return self.not_finite()
        if not np.isfinite(M_inv).all():
            return self.not_finite()
        M_inv = 0.5 * (M_inv + M_inv.T)
        b0 = d_hat - C
        drift = M_inv @ b0  # etadot at tau = 0
        J = Phi @ M_inv
        w = self.weights * self.weights
        residual = Phi @ drift + phidot_eta - zeta  # e at tau = 0
        J1, J2 = J[:p1], J[p1:]
        iterations, solved = 0, True

        def task_objective(rows: slice):
            Jw = J[rows].T * w[rows]
            return 2.0 * Jw @ J[rows], 2.0 * Jw @ residual[rows]

        # each stage's torque is clipped to its box (the tolerance may cross a
        # bound by ~1e-10), so the next stage's targets are reachable to rounding;
        # a stage that does not reach its tolerance keeps the previous stage's
        # (feasible) torque; a redundant arm's posture stage runs whatever the
        # earlier ones did, so the null space is never left to a stage that does
        # not weigh it
        H, g = task_objective(slice(0, p1))
        x, iterations, solved, _ = self._run(0, H, g, None, None, lo, hi)
        tau = np.clip(x, lo, hi)
        a1 = J1 @ tau
        H, g = task_objective(slice(p1, None))
        x, it, converged, ok = self._run(1, H, g, J1, a1, lo, hi)
        iterations, solved = iterations + it, solved and converged
        if ok:
            tau = np.clip(x, lo, hi)
        if self.redundant:
            u0 = np.zeros(k) if posture is None else np.asarray(posture, dtype=float)
            x, it, converged, ok = self._run(
                2, 2.0 * M_inv, 2.0 * (drift - u0), J, np.concatenate([a1, J2 @ tau]), lo, hi
            )
            iterations, solved = iterations + it, solved and converged
            if ok:
                tau = np.clip(x, lo, hi)
        etadot = np.linalg.solve(M, tau + b0)
        upper, lower = at_bounds(tau, lo, hi)
        active = np.where(lower, -1.0, np.where(upper, 1.0, 0.0))
        error = Phi @ etadot + phidot_eta - zeta
        deficit = np.array([np.linalg.norm(error[:p1]), np.linalg.norm(error[p1:])])
        return QPSolution(tau, etadot, active, deficit, iterations, solved)
