// The Pinocchio side of the compiled core, behind an Eigen-only interface.
//
// Only robot.cpp includes Pinocchio (the slow translation unit to compile);
// everything else sees a Robot with the calls the closed loop makes. The
// Pinocchio model is rebuilt from the Python model's joints, placements and
// inertias (mobman_pin/compiled/bridge.py), so nothing couples the Pinocchio the core was
// compiled against to the one that runs.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace mobman {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using VecRef = Eigen::Ref<const Vec>;  // a vector or a contiguous segment, without a copy
using MatRef = Eigen::Ref<const Mat>;  // a column-major matrix (or block), without a copy

/// One joint of the Python model, in Pinocchio's order (universe excluded).
struct JointSpec {
  std::string type;          // Pinocchio's shortname: JointModelRZ, JointModelPlanar, ...
  int parent;                // parent joint index (0: the universe)
  Eigen::Matrix4d placement; // joint placement in its parent's frame (homogeneous)
  Vec3 axis;                 // axis of an unaligned joint (unused otherwise)
  double mass;               // [kg]
  Vec3 lever;                // centre of mass in the joint frame [m]
  Mat3 inertia;              // rotational inertia about the centre of mass [kg m^2]
};

/// The end effector at one state with zero joint acceleration, in the world
/// frame (Pinocchio's LOCAL_WORLD_ALIGNED at the end-effector frame).
struct EndEffectorMotion {
  Vec3 position;                 // [m]
  Mat3 rotation;                 // R_ee, world from end effector
  Mat3 base_rotation;            // R_B, world from base (the planar root joint)
  Mat jacobian;                  // (6, nv): linear rows then angular rows
  Vec3 linear_velocity;          // [m/s]
  Vec3 angular_velocity;         // [rad/s]
  Vec3 classical_acceleration;   // linear, [m/s^2]
  Vec3 angular_acceleration;     // [rad/s^2]
};

/// etadot (eq. 5) and its Jacobians at one state: the twin of
/// mobman_pin/model/derivatives.py's ReducedDerivatives (docs/design.md, section 20).
/// Rows in eta order; dq's columns are Pinocchio's tangent space at q (the
/// perturbation integrate(q, dq)), in Pinocchio's joint order.
struct ReducedDerivatives {
  Vec etadot;  // (k,) [rad/s^2]
  Mat dq;      // d etadot / d q = -M~^-1 S^T d rnea/d q (k, nv)
  Mat deta;    // d etadot / d eta = -M~^-1 S^T d rnea/d v S (k, k) [1/s]
  Mat dtau;    // d etadot / d tau = M~^-1 (k, k), also d etadot / d d
};

/// One symplectic Euler step and its Jacobians: the twin of EulerStepDerivatives
/// (mobman_pin/model/derivatives.py; docs/design.md, section 20).
struct EulerStepDerivatives {
  Vec q, eta;                   // x+ = (q+ (nq,), eta+ (k,))
  Mat Fx, Fu;                   // d x+ / d x (nv + k, nv + k), d x+ / d tau (nv + k, k), tangent coordinates
  ReducedDerivatives dynamics;  // at the start of the step
};

struct RobotData;  // a Pinocchio Data: every consumer owns one
struct RobotDataDeleter {
  void operator()(RobotData *) const;
};
using RobotDataPtr = std::unique_ptr<RobotData, RobotDataDeleter>;

class Robot {
public:
  /// Builds the Pinocchio model; throws std::invalid_argument on an
  /// unsupported joint type.
  Robot(const std::vector<JointSpec> &joints, int end_effector_parent,
        const Eigen::Matrix4d &end_effector_placement, const Vec3 &gravity, const Vec &armature);
  ~Robot();
  Robot(const Robot &) = delete;
  Robot &operator=(const Robot &) = delete;

  int nq() const;
  int nv() const;
  /// (idx_q, nq) of each joint, for the caller to check against Python's.
  std::vector<std::pair<int, int>> joint_layout() const;

  RobotDataPtr make_data() const;

  /// M(q) (nv, nv, symmetric) by CRBA and b = C(q, v) v + g(q) by RNEA.
  void mass_and_bias(RobotData &data, const Vec &q, const VecRef &v, Mat &M, Vec &b) const;
  /// The same two passes without copies: M's upper triangle (CRBA leaves the
  /// strictly lower part unset) and b, in `data`, valid until its next use.
  struct MassAndBias {
    const Mat &upper;  // M(q), read where row <= column
    const Vec &bias;   // C(q, v) v + g(q)
  };
  MassAndBias mass_and_bias(RobotData &data, const Vec &q, const VecRef &v) const;
  /// The end effector's placement, Jacobian, velocity and acceleration at zero
  /// joint acceleration; with `drift`, also C(q, v)^T v - g(q) (nv,) from the
  /// same kinematics pass (see robot.cpp: O(n), without the Coriolis matrix).
  void end_effector_motion(RobotData &data, const Vec &q, const VecRef &v, EndEffectorMotion &out,
                           Vec *drift = nullptr) const;
  /// The end effector's position in the world [m].
  Vec3 end_effector_position(RobotData &data, const Vec &q) const;
  /// q (+) dv on the configuration manifold.
  void integrate(const Vec &q, const VecRef &dv, Vec &out) const;
  /// At each of N samples (rows of Q (N, nq), Eta (N, k), Torque (N, k) in
  /// eta order) of the rolling plant with null space S (nv, k): its
  /// acceleration etadot = M~^-1 (tau - S^T b), then RNEA at (q, S eta,
  /// S etadot); row i of the result (N, 9) is the spatial force the root
  /// joint passes to the robot (linear [N], angular [N m], in the root's
  /// frame) and the first three rows of the generalized force [N, N m]
  /// (mobman_pin/sim/ground.py, its Python twin).
  Mat ground_wrenches(const Mat &Q, const Mat &Eta, const Mat &Torque, const Mat &S) const;

  /// The rolling plant's acceleration etadot = M~^-1 (torque - S^T b) (k,)
  /// (eq. 5; MobileManipulator.state_derivative, its Python twin) for the
  /// null space S (nv, k), torque (k,) in eta order (tau + d).
  void forward_dynamics(RobotData &data, const VecRef &q, const VecRef &eta, const VecRef &torque, const MatRef &S,
                        Vec &etadot) const;
  /// etadot and its Jacobians with respect to q, eta and the torque, by
  /// Pinocchio's computeRNEADerivatives at (q, S eta, S etadot) and the chain
  /// rule through S (constant: Sdot = 0); forward_dynamics_derivatives in
  /// mobman_pin/model/derivatives.py is the Python twin (docs/design.md, section 20).
  void forward_dynamics_derivatives(RobotData &data, const VecRef &q, const VecRef &eta, const VecRef &torque,
                                    const MatRef &S, ReducedDerivatives &out) const;
  /// One symplectic Euler step of length dt [s] under the held torque,
  /// eta+ = eta + dt etadot, q+ = integrate(q, dt S eta+), and its Jacobians
  /// Fx, Fu with Pinocchio's dIntegrate (euler_step_derivatives, the Python twin).
  void euler_step_derivatives(RobotData &data, const VecRef &q, const VecRef &eta, const VecRef &torque, double dt,
                              const MatRef &S, EulerStepDerivatives &out) const;
  /// Pinocchio's computeRNEADerivatives alone at (q, v, a), its results left
  /// in data (the floor of forward_dynamics_derivatives, benchmarks/derivatives.py).
  void rnea_derivatives(RobotData &data, const VecRef &q, const VecRef &v, const VecRef &a) const;
  /// A data of the Robot's own, for the bindings' calls from Python (which
  /// hold the GIL: one at a time), as MobileManipulator.data in Python.
  RobotData &own_data() const;

private:
  void momentum_drift(RobotData &data, Vec &drift) const;  // after a kinematics pass with v
  // CRBA, RNEA at zero acceleration and M~'s Cholesky in data: etadot in data's scratch
  void reduced_acceleration(RobotData &data, const VecRef &q, const VecRef &eta, const VecRef &torque,
                            const MatRef &S) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// log3(R), Jlog3(R) and Hlog3(R, v) (v^T times the Hessian) of Pinocchio.
Vec3 log3(const Mat3 &R);
Mat3 jlog3(const Mat3 &R);
Mat3 hlog3(const Mat3 &R, const Vec3 &v);

}  // namespace mobman
