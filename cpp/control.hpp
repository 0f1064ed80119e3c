// The decoupling controller with a PD outer loop and the disturbance observer
// (mobman_pin/control/outputs.py, controller.py, observer.py; eqs. 12-24).
#pragma once

#include <Eigen/Cholesky>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "laws.hpp"
#include "qp.hpp"
#include "robot.hpp"
#include "signals.hpp"

namespace mobman {

/// The robot's reduction: v = S eta (eq. 3), and where eta's joints live in q.
struct Reduction {
  Mat S;                        // (nv, k)
  Eigen::VectorXi q_index;      // idx_q of each actuated joint
  Eigen::Array<bool, Eigen::Dynamic, 1> continuous;  // stored as (cos, sin)
  Vec q_neutral;                // Pinocchio's neutral configuration (nq,)

  int k() const { return static_cast<int>(S.cols()); }
  /// Precomputes the nonzeros of S (call once S is set).
  void prepare();
  /// v = S eta (nv,).
  void velocity(const Vec &eta, Vec &v) const;
  /// M~ = S^T M S (k, k) and C~ = S^T b (k,) (eq. 4), from S's few nonzeros;
  /// M is read in its upper triangle only (Robot::MassAndBias).
  void reduce(const Mat &M, const Vec &b, Mat &Mt, Vec &Ct) const;
  /// S^T x (k,).
  void project(const Vec &x, Vec &out) const;
  std::vector<std::vector<std::pair<int, double>>> columns;  // per column of S: (row, value)
  /// One product s_a M(a, b) s_b of an entry of S^T M S, M(a, b) at `offset`
  /// in M's column-major storage, taken from the upper triangle.
  struct MassTerm {
    int offset;
    double sa, sb;
  };
  /// The entry (i, j), i <= j, of M~: the sum of terms [first, last).
  struct MassEntry {
    int i, j, first, last;
  };
  std::vector<MassTerm> mass_terms;
  std::vector<MassEntry> mass_entries;
  /// S's nonzeros (row, column, value), column by column.
  struct Nonzero {
    int row, column;
    double value;
  };
  std::vector<Nonzero> nonzeros;
  /// Actuated joint angles (k,), continuous joints in (-pi, pi].
  Vec joint_positions(const Vec &q) const;
  void joint_positions(const Vec &q, Vec &out) const;
  /// q from the base pose (x, y, phi) and the actuated joint angles.
  Vec configuration(const Vec3 &pose, const Vec &angles) const;
};

/// y, Phi's blocks and Phidot eta at one state (mobman_pin/control/outputs.py, OutputState).
struct OutputState {
  Vec y, ydot, phidot_eta;
  Eigen::Matrix2d Phi_v, rotation;
  Mat Phi_r;
  Vec v;                        // scratch: S eta
  Mat J, J_angular, Jb;         // scratch: arm columns of the Jacobian, R_B^T J
};

/// The outputs of eq. 12 (mobman_pin/control/outputs.py, DecouplingOutputs).
struct Outputs {
  bool pose;                     // the "pose" kind (orientation rows)
  int p2;                        // rows of y2
  int position_rows;             // of them, position rows
  Vec o_star;                    // (position_rows,) [m]
  double o_star_z;               // [m]
  Mat3 rotation_star_t;          // R*^T
  Eigen::Matrix2d point_jacobian_body;
  double max_condition;
  Eigen::VectorXi arm_columns;   // velocity indices of the arm joints

  int p() const { return 2 + p2; }
  bool square(int n_arm) const { return p2 == n_arm; }
  /// Fills `out`; returns cond(Phi_r) if `check` and it is not below
  /// max_condition (a singular configuration), 0 otherwise.
  /// With `drift`, also C^T v - g (nv,) from the same Pinocchio pass (the observer's).
  double evaluate(const Robot &robot, RobotData &data, const Reduction &reduction, const Vec &q,
                  const Vec &eta, bool check, OutputState &out, EndEffectorMotion &scratch,
                  Vec *drift = nullptr) const;
  /// End effector (x, y, z) in the world for the outputs y.
  Vec3 end_effector(const OutputState &state, const Vec &y) const;
};

/// The sampled disturbance observer (mobman_pin/control/observer.py).
struct Observer {
  bool momentum;          // else the literal form (eq. 20)
  int order;
  Vec blend;              // 1 - exp(-l_i T)
  double inv_dt;          // [1/s]
  Vec estimate, first_stage, previous_momentum_term, previous_eta;
  bool has_previous = false;
  Vec half_beta, scaled_p, etadot, lumped;  // scratch

  /// Forget the past (DisturbanceObserver.reset): the next update only initialises.
  void reset(int k);
  void filter(const Vec &lumped);
  /// The new estimate; `drift` is C^T v - g (nv,) at this state (the momentum form's).
  const Vec &update(const Reduction &reduction, const Vec &eta, const Mat &M, const Vec &C, const Vec &drift,
                    const Vec &tau_previous);
};

/// The redundant arm's posture and limits (mobman_pin/control/controller.py, Redundancy).
struct Redundancy {
  double posture_kp, posture_kd, limit_gain, damping;  // [1/s^2], [1/s], [1/s^2], [-]
  double singular_condition;
  Vec posture, limit_low, limit_high;  // (n_arm,)
};

/// What one control step returns (mobman_pin/control/policy.py, ControlStep).
struct ControlStep {
  Vec tau, y, y_des, d_hat;
  Vec qp_active, qp_deficit;  // the torque QP's (k,) and (2,), when the controller has one
  Vec3 ee_des;
  double condition = 0.0;  // > 0: Phi_r was singular, nothing else is set
};

/// Everything Python sets of a controller (mobman_pin/control/controller.py, core_settings).
struct ControllerSettings {
  Outputs outputs;
  PlanarReference reference;
  ArmReference arm_reference;
  Vec kp, kd;
  Redundancy redundancy;
  bool observe_applied;
  std::optional<Observer> observer;  // none: PD
  std::optional<QPSettings> qp;      // none: the decoupling law alone
  std::optional<LawSettings> law;    // none: the PD outer loop, eq. 18 with kp, kd
};

/// The decoupling controller (eqs. 16-18), PD or PD-DOB.
struct Controller {
  const Robot *robot = nullptr;  // the nominal model
  Reduction reduction;
  Outputs outputs;
  PlanarReference reference;
  ArmReference arm_reference;
  Vec kp, kd;
  Redundancy redundancy;
  std::unique_ptr<Observer> observer;  // null: PD
  bool observe_applied;               // the observer uses the applied torque
  long damped_samples = 0;
  std::unique_ptr<TorqueQP> qp;  // null: the decoupling law alone (torque_qp.py)
  std::unique_ptr<Law> law;      // null: the PD outer loop (eq. 18)
  long unsolved_samples = 0;     // samples at which a QP stage missed its tolerance
  QPSolution qp_solution;
  Mat qp_Phi;                    // Phi (p, k) for the QP
  RobotDataPtr data;  // the outputs' kinematics pass, then the mass matrix and bias
  Vec tau_previous;
  // scratch
  OutputState out;
  EndEffectorMotion motion;
  Mat Mt;
  Mat Phi, Minv_PhiT, A, Phi_sharp, residual, N;  // the redundant arm's inverse
  Eigen::LLT<Mat> llt_M, llt_A;
  Mat PhiT_sharp, product, gram;  // Phi#^T, a product's result, Phi_r Phi_r^T
  Vec u0, angles;
  Vec drift, Ct, yd, yd_dot, yd_ddot, zeta, rhs, u;

  void start();  // allocate the Data and scratch once the robot is set, then reset
  /// Restart (DecouplingController.reset): no torque held, no damped sample, the observer's past forgotten.
  void reset();
  void compute(double t, const Vec &q, const Vec &eta, ControlStep &step);
  void applied(const Vec &tau) {
    if (observe_applied) tau_previous = tau;
  }
};

}  // namespace mobman
