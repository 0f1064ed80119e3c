// The decoupling controller and the observer; see control.hpp. Each function
// follows the Python reference named in its comment, in the same order of
// operations where that order decides the last bits.
#include "control.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>

namespace mobman {

Vec Reduction::joint_positions(const Vec &q) const {
  Vec out;
  joint_positions(q, out);
  return out;
}

void Reduction::joint_positions(const Vec &q, Vec &out) const {
  out.resize(k());
  for (int i = 0; i < k(); ++i)
    out[i] = continuous[i] ? std::atan2(q[q_index[i] + 1], q[q_index[i]]) : q[q_index[i]];
}

void Reduction::prepare() {
  columns.assign(k(), {});
  nonzeros.clear();
  for (int j = 0; j < k(); ++j)
    for (int a = 0; a < S.rows(); ++a)
      if (S(a, j) != 0.0) columns[j].emplace_back(a, S(a, j)), nonzeros.push_back({a, j, S(a, j)});
  // M~'s entries as flat lists of terms, in the order the sums take them
  const int nv = static_cast<int>(S.rows());
  mass_terms.clear(), mass_entries.clear();
  for (int i = 0; i < k(); ++i)
    for (int j = i; j < k(); ++j) {
      const int first = static_cast<int>(mass_terms.size());
      for (const auto &[a, sa] : columns[i])
        for (const auto &[b, sb] : columns[j]) mass_terms.push_back({std::max(a, b) * nv + std::min(a, b), sa, sb});
      mass_entries.push_back({i, j, first, static_cast<int>(mass_terms.size())});
    }
}

void Reduction::velocity(const Vec &eta, Vec &v) const {
  v.setZero(S.rows());
  for (const Nonzero &n : nonzeros) v[n.row] += n.value * eta[n.column];
}

void Reduction::reduce(const Mat &M, const Vec &b, Mat &Mt, Vec &Ct) const {
  project(b, Ct);
  const int n = k();
  Mt.resize(n, n);
  const double *m = M.data();
  const MassTerm *terms = mass_terms.data();
  for (const MassEntry &e : mass_entries) {
    double sum = 0.0;
    for (int t = e.first; t < e.last; ++t) sum += terms[t].sa * m[terms[t].offset] * terms[t].sb;
    Mt(e.i, e.j) = Mt(e.j, e.i) = sum;
  }
}

void Reduction::project(const Vec &x, Vec &out) const {
  out.resize(k());
  for (int j = 0; j < k(); ++j) {
    double c = 0.0;
    for (const auto &[a, s] : columns[j]) c += s * x[a];
    out[j] = c;
  }
}

Vec Reduction::configuration(const Vec3 &pose, const Vec &angles) const {
  Vec q = q_neutral;
  q[0] = pose[0], q[1] = pose[1], q[2] = std::cos(pose[2]), q[3] = std::sin(pose[2]);
  for (int i = 0; i < k(); ++i) {
    if (continuous[i]) {
      q[q_index[i]] = std::cos(angles[i]), q[q_index[i] + 1] = std::sin(angles[i]);
    } else {
      q[q_index[i]] = angles[i];
    }
  }
  return q;
}

namespace {

/// 2-norm condition number: closed form for 2x2 (outputs.condition_number).
double condition_number(const Mat &block) {
  if (block.rows() == 2 && block.cols() == 2) {
    const double a = block(0, 0), b = block(0, 1), c = block(1, 0), d = block(1, 1);
    const double det = std::abs(a * d - b * c), frobenius2 = a * a + b * b + c * c + d * d;
    if (det == 0.0) return std::numeric_limits<double>::infinity();
    const double root = std::sqrt(std::max(frobenius2 * frobenius2 - 4.0 * det * det, 0.0));
    return (frobenius2 + root) / (2.0 * det);
  }
  Eigen::JacobiSVD<Mat> svd(block);
  const Vec &s = svd.singularValues();
  return s[s.size() - 1] == 0.0 ? std::numeric_limits<double>::infinity() : s[0] / s[s.size() - 1];
}

/// Whether cond(block) > limit, with the determinant bound first
/// (outputs.exceeds_condition); `gram` is scratch for block block^T.
bool exceeds_condition(const Mat &block, double limit, Mat &gram) {
  gram = block * block.transpose();
  const double det = gram.determinant();
  if (det > 0.0 && std::pow(gram.trace(), static_cast<double>(gram.rows())) < limit * limit * det) return false;
  return condition_number(block) > limit;
}

/// A^-1 b for 2x2 A by Cramer's rule (controller.solve2).
Eigen::Vector2d solve2(const Eigen::Matrix2d &A, const Eigen::Vector2d &b) {
  const double det = A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
  return Eigen::Vector2d((A(1, 1) * b[0] - A(0, 1) * b[1]) / det, (A(0, 0) * b[1] - A(1, 0) * b[0]) / det);
}

}  // namespace

double Outputs::evaluate(const Robot &robot, RobotData &data, const Reduction &reduction, const Vec &q,
                         const Vec &eta, bool check, OutputState &out, EndEffectorMotion &m, Vec *drift) const {
  Vec &v = out.v;
  reduction.velocity(eta, v);
  robot.end_effector_motion(data, q, v, m, drift);
  const double x0 = q[0], y0 = q[1], c = q[2], s = q[3];
  const double vx = v[0], vy = v[1], w = v[2];
  const double j00 = point_jacobian_body(0, 0), j01 = point_jacobian_body(0, 1);
  const double j10 = point_jacobian_body(1, 0), j11 = point_jacobian_body(1, 1);
  const double ox = o_star[0], oy = o_star[1], e1 = eta[0], e2 = eta[1];

  // y1 = P_B + R o* (eq. 12), Phi_v = R J_o* (eq. 13), y1'' = omega x y1' at etadot = 0
  const double bx = j00 * e1 + j01 * e2, by = j10 * e1 + j11 * e2;
  const double y1dx = c * bx - s * by, y1dy = s * bx + c * by;
  out.Phi_v << c * j00 - s * j10, c * j01 - s * j11, s * j00 + c * j10, s * j01 + c * j11;
  out.rotation << c, -s, s, c;

  // y2 = R^T (p_ee - P_B) - o*, Phi_r = R^T J_ee (arm columns)
  const double rx = m.position[0] - x0, ry = m.position[1] - y0, rz = m.position[2];
  const int n_arm = static_cast<int>(arm_columns.size());
  Mat &J = out.J, &J_angular = out.J_angular, &Jb_full = out.Jb;
  J.resize(3, n_arm), J_angular.resize(3, n_arm);
  for (int j = 0; j < n_arm; ++j) {
    J.col(j) = m.jacobian.block<3, 1>(0, arm_columns[j]);
    J_angular.col(j) = m.jacobian.block<3, 1>(3, arm_columns[j]);
  }
  Jb_full.noalias() = m.base_rotation.transpose().lazyProduct(J);
  const double vbx = c * vx - s * vy, vby = s * vx + c * vy;
  const double rdx = m.linear_velocity[0] - vbx, rdy = m.linear_velocity[1] - vby;
  const double aex = m.classical_acceleration[0], aey = m.classical_acceleration[1];
  const double aez = m.classical_acceleration[2];
  const double ax = aex + w * vby + 2.0 * w * rdy - w * w * rx;
  const double ay = aey - w * vbx - 2.0 * w * rdx - w * w * ry;
  const double y2_all[3] = {c * rx + s * ry, c * ry - s * rx, rz};
  const double phidot_all[3] = {c * ax + s * ay, c * ay - s * ax, aez};

  const int n = position_rows;
  out.Phi_r.resize(p2, n_arm);
  out.Phi_r.topRows(n) = Jb_full.topRows(n);
  out.y.resize(p()), out.ydot.resize(p()), out.phidot_eta.resize(p());
  for (int i = 0; i < n; ++i) {
    out.y[2 + i] = y2_all[i] - o_star[i];
    out.phidot_eta[2 + i] = phidot_all[i];
  }
  if (pose) {  // the orientation rows (DecouplingOutputs._add_orientation)
    const Mat3 &R_ee = m.rotation;
    const Mat3 E = rotation_star_t * (m.base_rotation.transpose() * R_ee);
    const Vec3 relative = m.angular_velocity - Vec3(0.0, 0.0, w);
    const Vec3 w_rel = R_ee.transpose() * relative;
    const Vec3 w_rel_dot = R_ee.transpose() * (m.angular_acceleration - m.angular_velocity.cross(relative));
    const Mat3 Jlog = jlog3(E);
    out.Phi_r.bottomRows(3) = Jlog * (R_ee.transpose() * J_angular);
    const Vec3 phidot = hlog3(E, w_rel) * w_rel + Jlog * w_rel_dot;
    const Vec3 e = log3(E);
    for (int i = 0; i < 3; ++i) out.y[2 + n + i] = e[i], out.phidot_eta[2 + n + i] = phidot[i];
  }
  if (check) {
    const double cond = condition_number(out.Phi_r);
    if (!(cond < max_condition)) return cond;
  }
  out.y[0] = x0 + c * ox - s * oy, out.y[1] = y0 + s * ox + c * oy;
  out.ydot[0] = y1dx, out.ydot[1] = y1dy;
  out.ydot.tail(p2).noalias() = out.Phi_r.lazyProduct(eta.tail(n_arm));
  out.phidot_eta[0] = -w * y1dy, out.phidot_eta[1] = w * y1dx;
  return 0.0;
}

Vec3 Outputs::end_effector(const OutputState &state, const Vec &y) const {
  const Eigen::Vector2d xy = y.head<2>() + state.rotation * y.segment<2>(2);
  return Vec3(xy[0], xy[1], o_star_z + (p2 >= 3 ? y[4] : 0.0));
}

void Observer::reset(int k) {
  estimate = first_stage = Vec::Zero(k);
  has_previous = false;
}

void Observer::filter(const Vec &lumped) {
  if (order == 2) {
    first_stage = first_stage + blend.cwiseProduct(lumped - first_stage);
    estimate = estimate + blend.cwiseProduct(first_stage - estimate);
  } else {
    estimate = estimate + blend.cwiseProduct(lumped - estimate);
  }
}

const Vec &Observer::update(const Reduction &reduction, const Vec &eta, const Mat &M, const Vec &C,
                            const Vec &drift, const Vec &tau_previous) {
  if (momentum) {  // p' = tau + d + S^T (C^T v - g)
    reduction.project(drift, half_beta);
    half_beta *= 0.5;
    scaled_p.noalias() = M.lazyProduct(eta);
    scaled_p *= inv_dt;
    if (has_previous) {
      lumped = scaled_p - half_beta - previous_momentum_term - tau_previous;
      filter(lumped);
    }
    previous_momentum_term = scaled_p + half_beta;
  } else {  // eq. 19 with the backward-difference etadot
    if (has_previous) {
      etadot = (eta - previous_eta) * inv_dt;
      lumped.noalias() = M.lazyProduct(etadot);
      lumped += C;  // (M etadot + C) - tau, the Python order
      lumped -= tau_previous;
      filter(lumped);
    }
    previous_eta = eta;
  }
  has_previous = true;
  return estimate;
}

void Controller::start() {
  data = robot->make_data();
  reset();
}

void Controller::reset() {
  tau_previous = Vec::Zero(reduction.k());
  damped_samples = 0;
  if (observer) observer->reset(reduction.k());
  unsolved_samples = 0;
  if (qp) qp->reset();
  if (law) law->reset(outputs.p(), reduction.k());
}

void Controller::compute(double t, const Vec &q, const Vec &eta, ControlStep &step) {
  const int k = reduction.k(), n_arm = k - 2, p = outputs.p();
  const bool square = outputs.square(n_arm);
  const bool momentum = observer && observer->momentum;  // its drift comes with the outputs' kinematics
  step.condition = outputs.evaluate(*robot, *data, reduction, q, eta, square, out, motion,
                                    momentum ? &drift : nullptr);
  if (step.condition > 0.0) return;

  // (yd, yd', yd'') (DecouplingController.desired)
  yd.resize(p), yd_dot.resize(p), yd_ddot.resize(p), u.resize(k);
  reference(t, yd.data(), yd_dot.data(), yd_ddot.data());
  arm_reference(t, outputs.p2, yd.data() + 2, yd_dot.data() + 2, yd_ddot.data() + 2);
  if (law)  // the law in place of eq. 18 (OuterLoop.zeta)
    law->zeta(out.y, out.ydot, yd, yd_dot, yd_ddot, tau_previous, zeta);
  else
    zeta = yd_ddot - kd.cwiseProduct(out.ydot - yd_dot) - kp.cwiseProduct(out.y - yd);  // eq. 18

  // out.v = S eta, from the outputs' pass, whose results are all out of data now
  const Robot::MassAndBias passes = robot->mass_and_bias(*data, q, out.v);
  reduction.reduce(passes.upper, passes.bias, Mt, Ct);
  // the torque model (OuterLoop.torque_model): (M~, C~), or the law's (tde: M_bar, H_hat)
  const bool own_model = law && law->torque_model(Mt, Ct, eta, tau_previous);
  const Mat &M_model = own_model ? law->M : Mt;
  const Vec &C_model = own_model ? law->H : Ct;
  rhs = zeta - out.phidot_eta;
  if (square) {  // eqs. 16-17, block by block
    u.head<2>() = solve2(out.Phi_v, rhs.head<2>());
    if (n_arm == 2)
      u.tail<2>() = solve2(out.Phi_r, rhs.tail<2>());
    else
      u.tail(n_arm) = out.Phi_r.partialPivLu().solve(rhs.tail(n_arm));
  } else {  // the dynamically consistent inverse, a posture in the null space
    const bool damped = exceeds_condition(out.Phi_r, redundancy.singular_condition, gram);
    damped_samples += damped;
    Phi.setZero(p, k);
    Phi.topLeftCorner<2, 2>() = out.Phi_v;
    Phi.bottomRightCorner(outputs.p2, n_arm) = out.Phi_r;
    const double damping = damped ? redundancy.damping : 0.0;
    llt_M.compute(M_model);  // M~ (or M_bar) and A are symmetric positive definite
    Minv_PhiT = llt_M.solve(Phi.transpose());
    A.noalias() = Phi.lazyProduct(Minv_PhiT);
    if (damping != 0.0) A.diagonal().array() += damping * damping * A.trace() / p;
    llt_A.compute(A);
    PhiT_sharp = llt_A.solve(Minv_PhiT.transpose());
    Phi_sharp = PhiT_sharp.transpose();
    if (damping == 0.0) {  // one Newton step on Phi Phi# = I
      residual.noalias() = -Phi.lazyProduct(Phi_sharp);
      residual.diagonal().array() += 2.0;
      product.noalias() = Phi_sharp.lazyProduct(residual);
      Phi_sharp.swap(product);
    }
    N.noalias() = -Phi_sharp.lazyProduct(Phi);
    N.diagonal().array() += 1.0;
    // u0: a PD toward the posture plus the push back from the limits
    reduction.joint_positions(q, angles);
    const auto theta = angles.tail(n_arm);
    u0.setZero(k);
    for (int i = 0; i < n_arm; ++i) {
      double arm = redundancy.posture_kp * (redundancy.posture[i] - theta[i]) - redundancy.posture_kd * eta[2 + i];
      arm += redundancy.limit_gain * (std::max(redundancy.limit_low[i] - theta[i], 0.0) -
                                      std::max(theta[i] - redundancy.limit_high[i], 0.0));
      u0[2 + i] = arm;
    }
    u.noalias() = Phi_sharp.lazyProduct(rhs);
    u.noalias() += N.lazyProduct(u0);
  }
  step.tau.noalias() = M_model.lazyProduct(u);
  step.tau += C_model;
  if (observer) {
    step.d_hat = observer->update(reduction, eta, Mt, Ct, drift, tau_previous);
    step.tau -= step.d_hat;
  }
  if (qp) {  // DecouplingController.compute: the law's torque when within the bounds, else the QP's
    if (qp->within(step.tau, tau_previous)) {
      step.qp_active.setZero(k);
      step.qp_deficit.setZero(2);
    } else {
      qp_Phi.setZero(p, k);
      qp_Phi.topLeftCorner<2, 2>() = out.Phi_v;
      qp_Phi.bottomRightCorner(outputs.p2, n_arm) = out.Phi_r;
      if (square) u0.setZero(k);  // read by a redundant arm's stage only
      if (!observer) step.d_hat.setZero(k);
      qp->solve(M_model, C_model, step.d_hat, qp_Phi, out.phidot_eta, zeta, u0, tau_previous, qp_solution);
      unsolved_samples += !qp_solution.solved;
      step.tau = qp_solution.tau;
      step.qp_active = qp_solution.active;
      step.qp_deficit = qp_solution.deficit;
    }
  }
  if (law) law->record(out.Phi_v, out.Phi_r, out.phidot_eta, Mt, Ct);  // OuterLoop.record
  tau_previous = step.tau;
  step.y = out.y;
  step.y_des = yd;
  step.ee_des = outputs.end_effector(out, yd);
}

}  // namespace mobman
