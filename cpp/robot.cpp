// The only translation unit that includes Pinocchio (see robot.hpp).
//
// The model uses a joint collection of the joints a differential-drive
// mobile manipulator has (planar root, revolute, continuous, prismatic),
// not Pinocchio's default collection of 25 types: the same algorithms, a
// third of the compile time. Pinocchio's addJoint needs the mimic joint in
// the collection, so it is there too (never built).
#include "robot.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <stdexcept>

namespace mobman {

template<typename Scalar, int Options> struct Joints;

// The joint types, once for the models and once for their data (KIND: Model or Data).
#define MOBMAN_JOINT_TYPES(KIND)                                            \
  pinocchio::Joint##KIND##RevoluteTpl<Scalar, Options, 0>,                  \
    pinocchio::Joint##KIND##RevoluteTpl<Scalar, Options, 1>,                \
    pinocchio::Joint##KIND##RevoluteTpl<Scalar, Options, 2>,                \
    pinocchio::Joint##KIND##PlanarTpl<Scalar, Options>,                     \
    pinocchio::Joint##KIND##RevoluteUnalignedTpl<Scalar, Options>,          \
    pinocchio::Joint##KIND##PrismaticTpl<Scalar, Options, 0>,               \
    pinocchio::Joint##KIND##PrismaticTpl<Scalar, Options, 1>,               \
    pinocchio::Joint##KIND##PrismaticTpl<Scalar, Options, 2>,               \
    pinocchio::Joint##KIND##PrismaticUnalignedTpl<Scalar, Options>,         \
    pinocchio::Joint##KIND##RevoluteUnboundedTpl<Scalar, Options, 0>,       \
    pinocchio::Joint##KIND##RevoluteUnboundedTpl<Scalar, Options, 1>,       \
    pinocchio::Joint##KIND##RevoluteUnboundedTpl<Scalar, Options, 2>,       \
    pinocchio::Joint##KIND##RevoluteUnboundedUnalignedTpl<Scalar, Options>, \
    boost::recursive_wrapper<pinocchio::Joint##KIND##MimicTpl<Scalar, Options, Joints>>

template<typename _Scalar, int _Options> struct Joints {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef boost::variant<MOBMAN_JOINT_TYPES(Model)> JointModelVariant;
  typedef boost::variant<MOBMAN_JOINT_TYPES(Data)> JointDataVariant;
};
#undef MOBMAN_JOINT_TYPES

using Model = pinocchio::ModelTpl<double, 0, Joints>;
using Data = pinocchio::DataTpl<double, 0, Joints>;
using JointModel = pinocchio::JointModelTpl<double, 0, Joints>;
constexpr auto LWA = pinocchio::LOCAL_WORLD_ALIGNED;

struct RobotData {
  explicit RobotData(const Model &model) : data(model), zero(Vec::Zero(model.nv)) {}
  Data data;
  Vec zero;
  // momentum_drift's per-body sums (world frame); C++17's allocator aligns them
  std::vector<pinocchio::Force> momenta, weights;
  std::vector<pinocchio::Motion> velocities;
};

void RobotDataDeleter::operator()(RobotData *p) const { delete p; }

struct Robot::Impl {
  Model model;
  pinocchio::FrameIndex end_effector = 0;
};

namespace {

JointModel make_joint(const JointSpec &spec) {
  const std::string &t = spec.type;
  const Vec3 axis = spec.axis;
  if (t == "JointModelRX") return pinocchio::JointModelRX();
  if (t == "JointModelRY") return pinocchio::JointModelRY();
  if (t == "JointModelRZ") return pinocchio::JointModelRZ();
  if (t == "JointModelRUBX") return pinocchio::JointModelRUBX();
  if (t == "JointModelRUBY") return pinocchio::JointModelRUBY();
  if (t == "JointModelRUBZ") return pinocchio::JointModelRUBZ();
  if (t == "JointModelPX") return pinocchio::JointModelPX();
  if (t == "JointModelPY") return pinocchio::JointModelPY();
  if (t == "JointModelPZ") return pinocchio::JointModelPZ();
  if (t == "JointModelPlanar") return pinocchio::JointModelPlanar();
  if (t == "JointModelRevoluteUnaligned") return pinocchio::JointModelRevoluteUnaligned(axis);
  if (t == "JointModelRevoluteUnboundedUnaligned")
    return pinocchio::JointModelRevoluteUnboundedUnaligned(axis);
  if (t == "JointModelPrismaticUnaligned") return pinocchio::JointModelPrismaticUnaligned(axis);
  throw std::invalid_argument("the compiled core has no joint of type " + t);
}

pinocchio::SE3 placement(const Eigen::Matrix4d &h) {
  return pinocchio::SE3(Mat3(h.topLeftCorner<3, 3>()), Vec3(h.topRightCorner<3, 1>()));
}

}  // namespace

Robot::Robot(const std::vector<JointSpec> &joints, int end_effector_parent,
             const Eigen::Matrix4d &end_effector_placement, const Vec3 &gravity, const Vec &armature)
    : impl_(new Impl) {
  Model &model = impl_->model;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointSpec &spec = joints[i];
    if (spec.parent < 0 || spec.parent > static_cast<int>(i))
      throw std::invalid_argument("joint " + std::to_string(i + 1) + " has an invalid parent");
    auto id = model.addJoint(static_cast<pinocchio::JointIndex>(spec.parent), make_joint(spec),
                             placement(spec.placement), "joint_" + std::to_string(i + 1));
    model.inertias[id] = pinocchio::Inertia(spec.mass, spec.lever, spec.inertia);
  }
  if (end_effector_parent < 0 || end_effector_parent > static_cast<int>(joints.size()))
    throw std::invalid_argument("the end effector's parent joint is not in the model");
  impl_->end_effector = model.addFrame(pinocchio::Frame(
    "end_effector", static_cast<pinocchio::JointIndex>(end_effector_parent),
    placement(end_effector_placement), pinocchio::OP_FRAME));
  model.gravity.linear(gravity);
  if (armature.size() != model.nv) throw std::invalid_argument("armature must have nv entries");
  model.armature = armature;
}

Robot::~Robot() = default;

Mat Robot::ground_wrenches(const Mat &Q, const Mat &Eta, const Mat &Torque, const Mat &S) const {
  const Model &model = impl_->model;
  const Eigen::Index n = Q.rows(), k = S.cols();
  if (Q.cols() != model.nq || S.rows() != model.nv || Eta.rows() != n || Torque.rows() != n || Eta.cols() != k ||
      Torque.cols() != k)
    throw std::invalid_argument("ground_wrenches: Q (N, nq), Eta and Torque (N, k), S (nv, k)");
  Data data(model);
  Mat out(n, 9);
  Mat M(model.nv, model.nv), reduced(k, k);
  Vec q(model.nq), v(model.nv), a(model.nv), etadot(k);
  Eigen::LDLT<Mat> solver(k);
  for (Eigen::Index i = 0; i < n; ++i) {
    q = Q.row(i).transpose();
    v.noalias() = S * Eta.row(i).transpose();
    pinocchio::crba(model, data, q);
    M = data.M;
    M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
    const Vec &bias = pinocchio::nonLinearEffects(model, data, q, v);
    reduced.noalias() = S.transpose() * M * S;
    etadot = Torque.row(i).transpose();
    etadot.noalias() -= S.transpose() * bias;
    etadot = solver.compute(reduced).solve(etadot);
    a.noalias() = S * etadot;
    const Vec &generalized = pinocchio::rnea(model, data, q, v, a);
    out.block<1, 3>(i, 0) = data.f[1].linear().transpose();
    out.block<1, 3>(i, 3) = data.f[1].angular().transpose();
    out.block<1, 3>(i, 6) = generalized.head<3>().transpose();
  }
  return out;
}

int Robot::nq() const { return impl_->model.nq; }
int Robot::nv() const { return impl_->model.nv; }

std::vector<std::pair<int, int>> Robot::joint_layout() const {
  std::vector<std::pair<int, int>> out;
  for (std::size_t j = 1; j < impl_->model.joints.size(); ++j)
    out.emplace_back(impl_->model.joints[j].idx_q(), impl_->model.joints[j].nq());
  return out;
}

RobotDataPtr Robot::make_data() const { return RobotDataPtr(new RobotData(impl_->model)); }

void Robot::mass_and_bias(RobotData &d, const Vec &q, const VecRef &v, Mat &M, Vec &b) const {
  const MassAndBias passes = mass_and_bias(d, q, v);
  M = passes.upper;  // no allocation once M has its size
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  b = passes.bias;
}

Robot::MassAndBias Robot::mass_and_bias(RobotData &d, const Vec &q, const VecRef &v) const {
  const Model &model = impl_->model;
  const Mat &M = pinocchio::crba(model, d.data, q);
  return {M, pinocchio::nonLinearEffects(model, d.data, q, v)};
}

void Robot::end_effector_motion(RobotData &d, const Vec &q, const VecRef &v, EndEffectorMotion &out,
                                Vec *drift) const {
  const Model &model = impl_->model;
  Data &data = d.data;
  const auto frame = impl_->end_effector;
  pinocchio::forwardKinematics(model, data, q, v, d.zero);
  pinocchio::computeJointJacobians(model, data);
  pinocchio::updateFramePlacement(model, data, frame);
  out.position = data.oMf[frame].translation();
  out.rotation = data.oMf[frame].rotation();
  out.base_rotation = data.oMi[1].rotation();
  out.jacobian.setZero(6, model.nv);
  pinocchio::getFrameJacobian(model, data, frame, LWA, out.jacobian);
  const auto velocity = pinocchio::getFrameVelocity(model, data, frame, LWA);
  out.linear_velocity = velocity.linear();
  out.angular_velocity = velocity.angular();
  out.classical_acceleration = pinocchio::getFrameClassicalAcceleration(model, data, frame, LWA).linear();
  out.angular_acceleration = pinocchio::getFrameAcceleration(model, data, frame, LWA).angular();
  if (drift != nullptr) momentum_drift(d, *drift);
}

// C(q, v)^T v - g(q) without the Coriolis matrix. With Mdot = C + C^T,
// C^T v = Mdot v - C v. In the world frame the generalized momentum is
// p_j = S_j^T H_j, H_j the momentum of joint j's subtree, and
// p_j' = S_j'^T H_j + S_j^T H_j'; the second term at zero joint acceleration
// is RNEA's C v, and S_j' = v_j x S_j (S_j fixed in its body), so
// (C^T v)_j = (v_j x S_j)^T H_j = -S_j^T (v_j x* H_j). Gravity is
// g_j = S_j^T W_j, W_j the subtree's weight wrench sum of I_i (-a_g). So
// drift_j = -S_j^T (v_j x* H_j + W_j): one backward sum over the bodies of
// the forward-kinematics pass (world-frame velocities, data.J = S in the
// world). tests/test_core.py checks it against pinocchio.computeCoriolisMatrix.
void Robot::momentum_drift(RobotData &d, Vec &drift) const {
  const Model &model = impl_->model;
  Data &data = d.data;
  const auto n = model.njoints;
  auto &H = d.momenta, &W = d.weights;
  auto &V = d.velocities;
  H.resize(n), W.resize(n), V.resize(n);
  const pinocchio::Motion up = -model.gravity;
  for (pinocchio::JointIndex i = 1; i < static_cast<pinocchio::JointIndex>(n); ++i) {
    const pinocchio::Inertia world = model.inertias[i].se3Action(data.oMi[i]);
    V[i] = data.oMi[i].act(data.v[i]);
    H[i] = world * V[i];
    W[i] = world * up;
  }
  for (pinocchio::JointIndex i = n - 1; i > 0; --i) {
    const auto parent = model.parents[i];
    if (parent > 0) H[parent] += H[i], W[parent] += W[i];
  }
  drift.resize(model.nv);
  for (pinocchio::JointIndex i = 1; i < static_cast<pinocchio::JointIndex>(n); ++i) {
    const int iv = model.idx_vs[i], nvi = model.nvs[i];
    const pinocchio::Force wrench = V[i].cross(H[i]) + W[i];
    drift.segment(iv, nvi).noalias() = -data.J.middleCols(iv, nvi).transpose() * wrench.toVector();
  }
}

Vec3 Robot::end_effector_position(RobotData &d, const Vec &q) const {
  const Model &model = impl_->model;
  pinocchio::forwardKinematics(model, d.data, q);
  pinocchio::updateFramePlacement(model, d.data, impl_->end_effector);
  return d.data.oMf[impl_->end_effector].translation();
}

void Robot::integrate(const Vec &q, const VecRef &dv, Vec &out) const {
  out.resize(impl_->model.nq);
  pinocchio::integrate(impl_->model, q, dv, out);
}

Vec3 log3(const Mat3 &R) { return pinocchio::log3(R); }

Mat3 jlog3(const Mat3 &R) {
  Mat3 J;
  pinocchio::Jlog3(R, J);
  return J;
}

Mat3 hlog3(const Mat3 &R, const Vec3 &v) {
  Mat3 H;
  pinocchio::Hlog3(R, v, H);
  return H;
}

}  // namespace mobman
