// The torque-limited decoupling QP (mobman_pin/control/torque_qp.py; docs/design.md,
// section 17): the lexicographic stages y1 > y2 (> posture for a redundant
// arm), each one dense proxsuite QP in the torque tau alone (etadot follows
// from the model), warm-started from its previous sample. proxsuite is
// included by qp.cpp only.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

namespace mobman {

/// Everything Python sets of the QP (TorqueQP's constructor arguments and its constants).
struct QPSettings {
  Eigen::VectorXd tau_min, tau_max;  // (k,) [N m], +-inf: no bound
  Eigen::VectorXd rate_step;         // (k,) [N m] per sample, inf: no rate bound
  Eigen::VectorXd weights;           // (p,) [-]
  int p;                             // output rows, y1's two first
  bool redundant;                    // adds the posture stage
  bool warm_start;
  double tolerance, infeasibility;   // eps_abs; eps_primal_inf = eps_dual_inf
  int max_iterations, max_inner_iterations;
  int retry_iterations;              // the outer iterations of a stage's second, fresh try
  double active_tolerance;           // relative, for the active set
};

/// One sample's solution (mobman_pin/control/torque_qp.py, QPSolution).
struct QPSolution {
  Eigen::VectorXd tau, etadot, active, deficit;
  long iterations = 0;
  bool solved = true;
};

/// The stages' solvers; built once, reset between runs.
class TorqueQP {
 public:
  explicit TorqueQP(const QPSettings &settings);
  ~TorqueQP();
  TorqueQP(const TorqueQP &) = delete;
  TorqueQP &operator=(const TorqueQP &) = delete;

  /// Forget the previous solutions: the next solve starts cold.
  void reset();
  /// The sample's box (lo, hi) (k,): the bounds, within rate_step of the
  /// torque held over the last period where a joint has a rate bound.
  void box(const Eigen::VectorXd &tau_previous, Eigen::VectorXd &lo, Eigen::VectorXd &hi) const;
  /// Whether tau (k,) lies within the sample's box.
  bool within(const Eigen::VectorXd &tau, const Eigen::VectorXd &tau_previous) const;
  /// The stages at one sample (posture: u0 (k,), read for a redundant arm only).
  void solve(const Eigen::MatrixXd &M, const Eigen::VectorXd &C, const Eigen::VectorXd &d_hat,
             const Eigen::MatrixXd &Phi, const Eigen::VectorXd &phidot_eta, const Eigen::VectorXd &zeta,
             const Eigen::VectorXd &posture, const Eigen::VectorXd &tau_previous, QPSolution &out);
  const QPSettings &settings() const { return settings_; }
  int k() const { return static_cast<int>(settings_.tau_min.size()); }

 private:
  struct Stages;
  QPSettings settings_;
  std::vector<int> bounded_;
  bool rate_bound_ = false;  // some joint has a finite rate_step
  std::unique_ptr<Stages> stages_;
};

}  // namespace mobman
