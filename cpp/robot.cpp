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
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#include <cmath>
#include <stdexcept>
#include <utility>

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

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Per column of S: its nonzeros (row, value).
using Columns = std::vector<std::vector<std::pair<int, double>>>;

struct RobotData {
  explicit RobotData(const Model &model) : data(model), zero(Vec::Zero(model.nv)) {}
  Data data;
  Vec zero;
  // momentum_drift's per-body sums (world frame); C++17's allocator aligns them
  std::vector<pinocchio::Force> momenta, weights;
  std::vector<pinocchio::Motion> velocities;
  // the reduced dynamics and its derivatives (Robot::reduced_acceleration)
  Mat S;             // the S that `columns` was read from
  Columns columns;   // its nonzeros
  Vec v, a, u, rhs;  // S eta, S etadot, dt S eta+, etadot
  Mat Mt, J0, J1, dq_deta;  // M~ (then its Cholesky factor), dIntegrate's ARG0 and ARG1, dt J1 S
  Vec inverse_diagonal;     // 1 / diag(L), L the factor in Mt
  RowMat X;                 // [-S^T d rnea/d q, -S^T d rnea/d v S, I] (k, nv + 2k), then M~^-1 times it
};

void RobotDataDeleter::operator()(RobotData *p) const { delete p; }

struct Robot::Impl {
  Model model;
  pinocchio::FrameIndex end_effector = 0;
  RobotDataPtr own;  // Robot::own_data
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
  impl_->own = make_data();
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

namespace {

/// The nonzeros of S, read again only when S changes (compared entry by entry: nv k numbers).
const Columns &columns_of(RobotData &d, const MatRef &S) {
  if (d.S.rows() != S.rows() || d.S.cols() != S.cols() || d.S != S) {
    d.S = S;
    d.columns.assign(static_cast<std::size_t>(S.cols()), {});
    for (Eigen::Index j = 0; j < S.cols(); ++j)
      for (Eigen::Index r = 0; r < S.rows(); ++r)
        if (S(r, j) != 0.0) d.columns[j].emplace_back(static_cast<int>(r), S(r, j));
  }
  return d.columns;
}

/// A = L L^T in place, L in A's lower triangle (the upper is left as is) and
/// 1 / diag(L) in inverse_diagonal, as Plant::derivative factors M~ (small and
/// positive definite; Eigen's LLT costs more than the dynamics at k <= 10);
/// false if A is not positive definite.
bool cholesky_in_place(Mat &A, Vec &inverse_diagonal) {
  const Eigen::Index n = A.rows();
  inverse_diagonal.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    double d = A(j, j);
    for (Eigen::Index p = 0; p < j; ++p) d -= A(j, p) * A(j, p);
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    A(j, j) = d;
    const double inverse = 1.0 / d;
    inverse_diagonal[j] = inverse;
    for (Eigen::Index i = j + 1; i < n; ++i) {
      double x = A(i, j);
      for (Eigen::Index p = 0; p < j; ++p) x -= A(i, p) * A(j, p);
      A(i, j) = x * inverse;
    }
  }
  return true;
}

/// X <- (L L^T)^-1 X column by column, L and 1 / diag(L) from
/// cholesky_in_place (multiplications: a division per entry is what costs here).
void cholesky_solve(const Mat &L, const Vec &inverse_diagonal, Eigen::Ref<Mat> X) {
  const Eigen::Index n = L.rows();
  for (Eigen::Index c = 0; c < X.cols(); ++c) {
    double *x = X.col(c).data();
    for (Eigen::Index p = 0; p < n; ++p) {  // L y = x, by the columns of L
      const double *l = L.col(p).data();
      const double y = x[p] * inverse_diagonal[p];
      x[p] = y;
      for (Eigen::Index i = p + 1; i < n; ++i) x[i] -= l[i] * y;
    }
    for (Eigen::Index i = n - 1; i >= 0; --i) {  // L^T z = y
      const double *l = L.col(i).data();
      double z = x[i];
      for (Eigen::Index p = i + 1; p < n; ++p) z -= l[p] * x[p];
      x[i] = z * inverse_diagonal[i];
    }
  }
}

/// top = D bottom for D (nv, k) with few nonzeros (dt J1 S: J1 is the
/// identity but on the root, S has one nonzero per joint row).
void sparse_times(const Mat &D, const Eigen::Ref<const Mat> &bottom, Eigen::Ref<Mat> top) {
  top.setZero();
  for (Eigen::Index j = 0; j < D.cols(); ++j)
    for (Eigen::Index r = 0; r < D.rows(); ++r)
      if (const double c = D(r, j); c != 0.0) top.row(r) += c * bottom.row(j);
}

/// X <- (L L^T)^-1 X for a row-major X of many columns, by whole rows (long
/// contiguous axpys, where a column at a time is short loops); L and
/// 1 / diag(L) from cholesky_in_place.
void cholesky_solve_rows(const Mat &L, const Vec &inverse_diagonal, RowMat &X) {
  const Eigen::Index n = L.rows();
  for (Eigen::Index p = 0; p < n; ++p) {  // L Y = X
    X.row(p) *= inverse_diagonal[p];
    for (Eigen::Index i = p + 1; i < n; ++i) X.row(i) -= L(i, p) * X.row(p);
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {  // L^T Z = Y
    for (Eigen::Index p = i + 1; p < n; ++p) X.row(i) -= L(p, i) * X.row(p);
    X.row(i) *= inverse_diagonal[i];
  }
}

/// out = scale S x (nv,), from S's nonzeros.
void times_S(const Columns &columns, const Vec &x, double scale, Vec &out, Eigen::Index nv) {
  out.setZero(nv);
  for (std::size_t j = 0; j < columns.size(); ++j)
    for (const auto &[r, s] : columns[j]) out[r] += scale * s * x[static_cast<Eigen::Index>(j)];
}

}  // namespace

RobotData &Robot::own_data() const { return *impl_->own; }

// M~ = S^T M S and C~ = S^T b from CRBA (M's upper triangle) and RNEA at zero
// acceleration, M~'s Cholesky factor kept in data.Mt and etadot = M~^-1 (torque - C~)
// in data.rhs: the plant's derivative (Plant::derivative) with a general S.
void Robot::reduced_acceleration(RobotData &d, const VecRef &q, const VecRef &eta, const VecRef &torque,
                                 const MatRef &S) const {
  const Model &model = impl_->model;
  const Eigen::Index nv = model.nv, k = S.cols();
  if (q.size() != model.nq || S.rows() != nv || eta.size() != k || torque.size() != k)
    throw std::invalid_argument("the reduced dynamics take q (nq,), S (nv, k), eta and the torque (k,)");
  const Columns &columns = columns_of(d, S);
  d.v.setZero(nv);
  for (Eigen::Index j = 0; j < k; ++j)
    for (const auto &[r, s] : columns[j]) d.v[r] += s * eta[j];
  const Mat &M = pinocchio::crba(model, d.data, q);  // upper triangle
  const Vec &b = pinocchio::nonLinearEffects(model, d.data, q, d.v);
  d.Mt.resize(k, k);
  d.rhs = torque;
  for (Eigen::Index i = 0; i < k; ++i) {
    for (const auto &[r, s] : columns[i]) d.rhs[i] -= s * b[r];
    for (Eigen::Index j = 0; j <= i; ++j) {
      double sum = 0.0;
      for (const auto &[r, s] : columns[i])
        for (const auto &[c, t] : columns[j]) sum += s * t * (r <= c ? M(r, c) : M(c, r));
      d.Mt(i, j) = d.Mt(j, i) = sum;
    }
  }
  if (!cholesky_in_place(d.Mt, d.inverse_diagonal))
    throw std::runtime_error("the reduced inertia M~ is not positive definite");
  cholesky_solve(d.Mt, d.inverse_diagonal, Eigen::Map<Mat>(d.rhs.data(), k, 1));
}

void Robot::rnea_derivatives(RobotData &d, const VecRef &q, const VecRef &v, const VecRef &a) const {
  const Model &model = impl_->model;
  if (q.size() != model.nq || v.size() != model.nv || a.size() != model.nv)
    throw std::invalid_argument("rnea_derivatives takes q (nq,), v and a (nv,)");
  pinocchio::computeRNEADerivatives(model, d.data, q, v, a);
}

void Robot::forward_dynamics(RobotData &d, const VecRef &q, const VecRef &eta, const VecRef &torque,
                             const MatRef &S, Vec &etadot) const {
  reduced_acceleration(d, q, eta, torque, S);
  etadot = d.rhs;
}

// Eq. 4 differentiated (docs/design.md, section 20): S^T rnea(q, S eta, S etadot)
// = tau + d with Sdot = 0 and d rnea / d a = M gives d etadot / d q = -M~^-1
// S^T d rnea/d q, d etadot / d eta = -M~^-1 S^T d rnea/d v S and d etadot /
// d tau = M~^-1, computeRNEADerivatives at (q, S eta, S etadot). The Python
// twin takes M~^-1 S^T from the KKT inverse of Pinocchio's constrained
// Cholesky; here M~'s own Cholesky (the same matrices, tests/test_reduced_derivatives.py).
void Robot::forward_dynamics_derivatives(RobotData &d, const VecRef &q, const VecRef &eta, const VecRef &torque,
                                         const MatRef &S, ReducedDerivatives &out) const {
  const Model &model = impl_->model;
  const Eigen::Index nv = model.nv, k = S.cols();
  reduced_acceleration(d, q, eta, torque, S);
  const Columns &columns = d.columns;
  out.etadot = d.rhs;
  times_S(columns, d.rhs, 1.0, d.a, nv);
  pinocchio::computeRNEADerivatives(model, d.data, q, d.v, d.a);
  const Mat &dtau_dq = d.data.dtau_dq, &dtau_dv = d.data.dtau_dv;
  RowMat &X = d.X;  // [-S^T d rnea/d q, -S^T d rnea/d v S, I], then M~^-1 times it: one solve
  X.resize(k, nv + 2 * k);
  X.rightCols(k).setIdentity();
  for (Eigen::Index i = 0; i < k; ++i) {
    auto row = X.row(i);
    row.head(nv).setZero();
    for (const auto &[r, s] : columns[i]) row.head(nv) -= s * dtau_dq.row(r);
    for (Eigen::Index j = 0; j < k; ++j) {
      double sum = 0.0;
      for (const auto &[r, s] : columns[i])
        for (const auto &[c, t] : columns[j]) sum += s * t * dtau_dv(r, c);
      row[nv + j] = -sum;
    }
  }
  cholesky_solve_rows(d.Mt, d.inverse_diagonal, X);
  out.dq = X.leftCols(nv);
  out.deta = X.middleCols(nv, k);
  out.dtau = X.rightCols(k);
}

// The step of crocoddyl's IntegratedActionModelEuler on x = (q, eta), with
// J0 = dIntegrate(q, u, ARG0) and J1 = dIntegrate(q, u, ARG1), u = dt S eta+:
// Fx = [[J0 + dt J1 S (dt f_q), dt J1 S (I + dt f_eta)], [dt f_q, I + dt f_eta]],
// Fu = [[dt J1 S (dt f_tau)], [dt f_tau]] (euler_step_derivatives, the Python twin).
void Robot::euler_step_derivatives(RobotData &d, const VecRef &q, const VecRef &eta, const VecRef &torque,
                                   double dt, const MatRef &S, EulerStepDerivatives &out) const {
  const Model &model = impl_->model;
  const Eigen::Index nv = model.nv, k = S.cols();
  forward_dynamics_derivatives(d, q, eta, torque, S, out.dynamics);
  const ReducedDerivatives &f = out.dynamics;
  const Columns &columns = d.columns;
  out.eta = eta + dt * f.etadot;
  times_S(columns, out.eta, dt, d.u, nv);
  out.q.resize(model.nq);
  pinocchio::integrate(model, q, d.u, out.q);
  d.J0.setZero(nv, nv);  // dIntegrate writes the joints' diagonal blocks only
  d.J1.setZero(nv, nv);
  pinocchio::dIntegrate(model, q, d.u, d.J0, pinocchio::ARG0);
  pinocchio::dIntegrate(model, q, d.u, d.J1, pinocchio::ARG1);
  d.dq_deta.resize(nv, k);  // d q+ / d eta+ = dt J1 S
  for (Eigen::Index j = 0; j < k; ++j) {
    d.dq_deta.col(j).setZero();
    for (const auto &[r, s] : columns[j]) d.dq_deta.col(j) += (dt * s) * d.J1.col(r);
  }
  out.Fx.resize(nv + k, nv + k);
  out.Fx.bottomLeftCorner(k, nv) = dt * f.dq;  // d eta+ / d x
  out.Fx.bottomRightCorner(k, k) = dt * f.deta;
  out.Fx.bottomRightCorner(k, k).diagonal().array() += 1.0;
  sparse_times(d.dq_deta, out.Fx.bottomRows(k), out.Fx.topRows(nv));  // d q+ / d eta+ . d eta+ / d x
  out.Fx.topLeftCorner(nv, nv) += d.J0;
  out.Fu.resize(nv + k, k);
  out.Fu.bottomRows(k) = dt * f.dtau;
  sparse_times(d.dq_deta, out.Fu.bottomRows(k), out.Fu.topRows(nv));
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
