// The torque-limited decoupling QP on proxsuite's dense solver: the same
// stages, settings and order as mobman_pin/control/torque_qp.py.
#include "qp.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <proxsuite/proxqp/dense/dense.hpp>
#include <stdexcept>

namespace mobman {

namespace dense = proxsuite::proxqp::dense;
using proxsuite::proxqp::InitialGuessStatus;
using proxsuite::proxqp::QPSolverOutput;
using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;

struct TorqueQP::Stages {
  std::vector<dense::QP<double>> qp;
  std::vector<char> started;  // per stage: initialised
  std::vector<Vec> guess;     // per stage: its last active set (-1, 0, +1 per joint); empty: none
  Mat C;       // (bounded, k): the rows selecting the bounded torques
  // scratch
  Mat M_inv, J, J1, Jw, H;
  Vec l, u, lo, hi, g, b0, drift, w, residual, x, a1, a;
};

TorqueQP::TorqueQP(const QPSettings &s) : settings_(s) {
  const int k = this->k();
  if (s.tau_max.size() != k || s.rate_step.size() != k || s.weights.size() != s.p || s.p < 3 || s.p > k)
    throw std::invalid_argument("TorqueQP: tau_min, tau_max, rate_step (k,), weights (p,) with 2 < p <= k");
  // torque_qp.py checks these for its own settings; a settings object made by hand is checked here
  for (int j = 0; j < k; ++j)
    if (std::isnan(s.tau_min[j]) || std::isnan(s.tau_max[j]) || s.tau_min[j] > s.tau_max[j] ||
        !(s.rate_step[j] > 0.0))
      throw std::invalid_argument("TorqueQP: tau_min <= tau_max (not NaN) and rate_step > 0 at every joint");
  if (!(s.weights.array() > 0.0).all() || !s.weights.allFinite())
    throw std::invalid_argument("TorqueQP: every weight finite and > 0");
  if (!(s.tolerance > 0.0) || !std::isfinite(s.tolerance) || !(s.infeasibility > 0.0) ||
      !(s.active_tolerance >= 0.0) || s.max_iterations < 1 || s.max_inner_iterations < 1 || s.retry_iterations < 1)
    throw std::invalid_argument("TorqueQP: tolerances > 0 and iteration limits >= 1");
  for (int j = 0; j < k; ++j) {
    rate_bound_ = rate_bound_ || std::isfinite(s.rate_step[j]);
    if (std::isfinite(s.tau_min[j]) || std::isfinite(s.tau_max[j]) || std::isfinite(s.rate_step[j]))
      bounded_.push_back(j);
  }
  reset();
}

TorqueQP::~TorqueQP() = default;

void TorqueQP::reset() {
  const QPSettings &s = settings_;
  const int k = this->k(), m = static_cast<int>(bounded_.size());
  auto stages = std::make_unique<Stages>();
  std::vector<int> rows = {0, 2};  // torque_qp.py, TorqueQP._equalities
  if (s.redundant) rows.push_back(s.p);
  for (int n_eq : rows) {
    stages->qp.emplace_back(k, n_eq, m);
    auto &set = stages->qp.back().settings;
    set.eps_abs = s.tolerance;
    set.eps_rel = 0.0;
    set.max_iter = s.max_iterations;
    set.max_iter_in = s.max_inner_iterations;
    set.eps_primal_inf = s.infeasibility;
    set.eps_dual_inf = s.infeasibility;
    set.initial_guess = s.warm_start ? InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT
                                     : InitialGuessStatus::EQUALITY_CONSTRAINED_INITIAL_GUESS;
  }
  stages->started.assign(rows.size(), 0);
  stages->guess.assign(rows.size(), Vec());
  stages->C = Mat::Zero(m, k);
  for (int r = 0; r < m; ++r) stages->C(r, bounded_[r]) = 1.0;
  stages_ = std::move(stages);
}

void TorqueQP::box(const Vec &tau_previous, Vec &lo, Vec &hi) const {
  const QPSettings &s = settings_;
  if (!rate_bound_) {
    lo = s.tau_min;
    hi = s.tau_max;
    return;
  }
  lo = (tau_previous - s.rate_step).cwiseMax(s.tau_min).cwiseMin(s.tau_max);
  hi = (tau_previous + s.rate_step).cwiseMax(s.tau_min).cwiseMin(s.tau_max);
}

bool TorqueQP::within(const Vec &tau, const Vec &tau_previous) const {
  Stages &st = *stages_;
  box(tau_previous, st.lo, st.hi);
  return (tau.array() >= st.lo.array()).all() && (tau.array() <= st.hi.array()).all();
}

namespace {

/// Whether a torque t [N m] holds a finite bound: within active_tolerance
/// (1 + |bound|) of it (torque_qp.py, at_bounds; an infinite one never).
bool at_upper(double t, double hi, double tolerance) {
  return t >= hi - tolerance * (1.0 + (std::isfinite(hi) ? std::abs(hi) : 0.0));
}
bool at_lower(double t, double lo, double tolerance) {
  return t <= lo + tolerance * (1.0 + (std::isfinite(lo) ? std::abs(lo) : 0.0));
}

/// One stage by proxsuite: init the first time, update after, warm-started;
/// if that misses the tolerance, once more from a fresh start (torque_qp.py,
/// _proxsuite_run); (iterations, solved). A stage without equalities (the
/// first) passes A = b = nullptr.
/// usable: solved, or stopped at the iteration limit with its primal and
/// dual residuals within USABLE_RESIDUAL (torque_qp.py, _outcome).
struct StageOutcome {
  long iterations = 0;
  bool solved = true, usable = true;
};

StageOutcome proxsuite_run(dense::QP<double> &qp, char &started, const QPSettings &s, const Mat &H, const Vec &g,
                           const Mat *A, const Vec *b, const Mat &C, const Vec &l, const Vec &u, Vec &x) {
  constexpr double kUsableResidual = 1e-6;  // USABLE_RESIDUAL
  using proxsuite::nullopt;
  auto load = [&](bool first) {
    if (A) {
      if (first) qp.init(H, g, *A, *b, C, l, u);
      else qp.update(H, g, *A, *b, C, l, u);
    } else {
      if (first) qp.init(H, g, nullopt, nullopt, C, l, u);
      else qp.update(H, g, nullopt, nullopt, C, l, u);
    }
  };
  load(!started);
  started = 1;
  qp.solve();
  long iterations = static_cast<long>(qp.results.info.iter);
  bool solved = qp.results.info.status == QPSolverOutput::PROXQP_SOLVED;
  if (!solved && s.warm_start) {
    qp.settings.initial_guess = InitialGuessStatus::EQUALITY_CONSTRAINED_INITIAL_GUESS;
    qp.settings.max_iter = s.retry_iterations;
    load(true);
    qp.solve();
    qp.settings.initial_guess = InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
    qp.settings.max_iter = s.max_iterations;
    iterations += static_cast<long>(qp.results.info.iter);
    solved = qp.results.info.status == QPSolverOutput::PROXQP_SOLVED;
  }
  x = qp.results.x;
  const bool near = std::max(qp.results.info.pri_res, qp.results.info.dua_res) <= kUsableResidual;
  const bool stopped = qp.results.info.status == QPSolverOutput::PROXQP_MAX_ITER_REACHED;  // not infeasible
  const bool usable = solved || (stopped && x.allFinite() && near);
  return {iterations, solved, usable};
}

/// The stage's optimum from its last active set, checked by the KKT
/// conditions (torque_qp.py, TorqueQP._from_active_set); false if the check fails.
bool from_active_set(const Vec &guess, const Mat &H, const Vec &g, const Mat *A, const Vec *b, const Vec &lo,
                     const Vec &hi, Vec &x) {
  constexpr double kRegularization = 1e-10, kTolerance = 1e-12;  // ACTIVE_SET_REGULARIZATION, _TOLERANCE
  constexpr int kSteps = 3;                                       // ACTIVE_SET_STEPS
  const int k = static_cast<int>(guess.size()), n_eq = A ? static_cast<int>(A->rows()) : 0;
  std::vector<int> free, held;
  x.resize(k);
  for (int j = 0; j < k; ++j) {
    if (guess[j] > 0) x[j] = hi[j];
    else if (guess[j] < 0) x[j] = lo[j];
    else x[j] = 0.0;
    (guess[j] != 0 ? held : free).push_back(j);
  }
  const int n_free = static_cast<int>(free.size());
  Mat K = Mat::Zero(n_free + n_eq, n_free + n_eq);
  Vec rhs(n_free + n_eq);
  double scale = 0.0;
  for (int a = 0; a < n_free; ++a) scale = std::max(scale, std::abs(H(free[a], free[a])));
  scale = std::max(scale, 1.0);
  for (int a = 0; a < n_free; ++a) {
    for (int c = 0; c < n_free; ++c) K(a, c) = H(free[a], free[c]);
    K(a, a) += kRegularization * scale;
    double r = g[free[a]];
    for (int j : held) r += H(free[a], j) * x[j];
    rhs[a] = -r;
  }
  for (int e = 0; e < n_eq; ++e) {
    double r = (*b)[e];
    for (int j : held) r -= (*A)(e, j) * x[j];
    rhs[n_free + e] = r;
    for (int a = 0; a < n_free; ++a) {
      K(a, n_free + e) = (*A)(e, free[a]);
      K(n_free + e, a) = (*A)(e, free[a]);
    }
  }
  const Eigen::PartialPivLU<Mat> lu(K);
  Vec solution = lu.solve(rhs), shifted;
  for (int step = 0; step < kSteps; ++step) {  // proximal steps from the last solution
    shifted = rhs;
    shifted.head(n_free) += kRegularization * scale * solution.head(n_free);
    solution = lu.solve(shifted);
  }
  if (!solution.allFinite()) return false;
  for (int a = 0; a < n_free; ++a) x[free[a]] = solution[a];
  const Vec Hx = H * x;
  Vec gradient = Hx + g;
  if (n_eq) gradient += A->transpose() * solution.tail(n_eq);
  const double dual = kTolerance * (1.0 + Hx.cwiseAbs().maxCoeff() + g.cwiseAbs().maxCoeff());
  const double primal = kTolerance * (1.0 + x.cwiseAbs().maxCoeff());
  for (int j : free)
    if (std::abs(gradient[j]) > dual || x[j] < lo[j] - primal || x[j] > hi[j] + primal) return false;
  for (int j : held)  // at an upper bound the multiplier -gradient is >= 0, at a lower one gradient is
    if ((guess[j] > 0 && gradient[j] > dual) || (guess[j] < 0 && gradient[j] < -dual)) return false;
  if (n_eq && ((*A) * x - *b).cwiseAbs().maxCoeff() > primal * (1.0 + b->cwiseAbs().maxCoeff())) return false;
  return true;
}

}  // namespace

void TorqueQP::solve(const Mat &M, const Vec &C, const Vec &d_hat, const Mat &Phi, const Vec &phidot_eta,
                     const Vec &zeta, const Vec &posture, const Vec &tau_previous, QPSolution &out) {
  const QPSettings &s = settings_;
  const int k = this->k(), p1 = 2, p2 = s.p - 2, m = static_cast<int>(bounded_.size());
  Stages &st = *stages_;
  // a diverging run's inputs: NaN torques, no solve, no warm start touched (torque_qp.py, not_finite)
  auto not_finite = [&]() {
    out.tau = Vec::Constant(k, std::numeric_limits<double>::quiet_NaN());
    out.etadot = out.tau;
    out.active = Vec::Zero(k);
    out.deficit = Vec::Constant(2, std::numeric_limits<double>::quiet_NaN());
    out.iterations = 0;
    out.solved = false;
  };
  if (!M.allFinite() || !C.allFinite() || !d_hat.allFinite() || !Phi.allFinite() || !phidot_eta.allFinite() ||
      !zeta.allFinite() || (s.redundant && !posture.allFinite()) || !tau_previous.allFinite())
    return not_finite();
  box(tau_previous, st.lo, st.hi);
  st.l.resize(m);
  st.u.resize(m);
  for (int r = 0; r < m; ++r) {
    st.l[r] = st.lo[bounded_[r]];
    st.u[r] = st.hi[bounded_[r]];
  }
  // as torque_qp.py: M~^-1 by LU (numpy's inv), symmetrised
  st.M_inv = M.partialPivLu().inverse();
  if (!st.M_inv.allFinite()) return not_finite();  // numpy's inv raises there
  st.M_inv = 0.5 * (st.M_inv + st.M_inv.transpose()).eval();
  st.b0 = d_hat - C;
  st.drift.noalias() = st.M_inv * st.b0;
  st.J.noalias() = Phi * st.M_inv;
  st.w = s.weights.array().square();
  st.residual.noalias() = Phi * st.drift;
  st.residual += phidot_eta - zeta;
  out.iterations = 0;

  auto task = [&](int first, int rows) {
    const auto Ji = st.J.middleRows(first, rows);
    st.Jw = Ji.transpose() * st.w.segment(first, rows).asDiagonal();
    st.H.noalias() = 2.0 * st.Jw * Ji;
    st.g.noalias() = 2.0 * st.Jw * st.residual.segment(first, rows);
  };
  auto clip = [&]() { out.tau = st.x.cwiseMax(st.lo).cwiseMin(st.hi); };
  // one stage: from its last active set where the KKT check passes, else proxsuite (torque_qp.py, _run)
  auto run = [&](int stage, const Mat *A, const Vec *b) -> StageOutcome {
    StageOutcome result;
    Vec &guess = st.guess[stage];
    if (!(s.warm_start && guess.size() == k && from_active_set(guess, st.H, st.g, A, b, st.lo, st.hi, st.x)))
      result = proxsuite_run(st.qp[stage], st.started[stage], s, st.H, st.g, A, b, st.C, st.l, st.u, st.x);
    if (!result.usable) {
      guess.resize(0);
      return result;
    }
    guess = Vec::Zero(k);
    for (int j : bounded_) {
      const double t = std::min(std::max(st.x[j], st.lo[j]), st.hi[j]);
      if (at_upper(t, st.hi[j], s.active_tolerance)) guess[j] = 1.0;
      else if (at_lower(t, st.lo[j], s.active_tolerance)) guess[j] = -1.0;
    }
    return result;
  };

  task(0, p1);
  const StageOutcome first = run(0, nullptr, nullptr);
  out.iterations += first.iterations;
  out.solved = first.solved;
  clip();
  st.a1.noalias() = st.J.topRows(p1) * out.tau;
  task(p1, p2);
  st.J1 = st.J.topRows(p1);
  const StageOutcome second = run(1, &st.J1, &st.a1);
  out.iterations += second.iterations;
  out.solved = out.solved && second.solved;
  if (second.usable) clip();
  if (s.redundant) {  // the posture stage runs whatever the earlier ones did (torque_qp.py)
    st.H = 2.0 * st.M_inv;
    st.g = 2.0 * (st.drift - posture);
    st.a.resize(s.p);
    st.a.head(p1) = st.a1;
    st.a.tail(p2) = st.J.bottomRows(p2) * out.tau;
    const StageOutcome third = run(2, &st.J, &st.a);
    out.iterations += third.iterations;
    out.solved = out.solved && third.solved;
    if (third.usable) clip();
  }
  out.etadot = M.partialPivLu().solve(out.tau + st.b0);
  out.active = Vec::Zero(k);
  for (int j = 0; j < k; ++j) {
    if (at_upper(out.tau[j], st.hi[j], s.active_tolerance)) out.active[j] = 1.0;
    if (at_lower(out.tau[j], st.lo[j], s.active_tolerance)) out.active[j] = -1.0;
  }
  const Vec error = Phi * out.etadot + phidot_eta - zeta;
  out.deficit.resize(2);
  out.deficit << error.head(p1).norm(), error.tail(p2).norm();
}

}  // namespace mobman
