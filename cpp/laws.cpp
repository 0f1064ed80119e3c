// The control laws; see laws.hpp.
#include "laws.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace mobman {

std::string LawSettings::misfit(long p, long k) const {
  auto entries = [](long size, long expected, const char *name) -> std::string {
    if (size == expected) return "";
    return std::string("law.") + name + " has " + std::to_string(size) + " entries, not " + std::to_string(expected);
  };
  auto size = [p, &entries](const Vec &v, const char *name) { return entries(v.size(), p, name); };
  std::string why;
  switch (kind) {
    case kPid:
      for (auto [v, name] : {std::pair{&kp, "kp"}, {&kd, "kd"}, {&ki, "ki"}, {&integral_limit, "integral_limit"}})
        if (why.empty()) why = size(*v, name);
      break;
    case kSlidingMode:
      for (auto [v, name] : {std::pair{&slope, "slope"}, {&gain, "gain"}, {&layer, "layer"}})
        if (why.empty()) why = size(*v, name);
      break;
    case kSuperTwisting:
      for (auto [v, name] : {std::pair{&slope, "slope"}, {&k1, "k1"}, {&k2, "k2"}})
        if (why.empty()) why = size(*v, name);
      break;
    case kTimeDelay:
      for (auto [v, name] : {std::pair{&kp, "kp"}, {&kd, "kd"}})
        if (why.empty()) why = size(*v, name);
      if (why.empty() && m_bar.size() != 0) why = entries(m_bar.size(), k, "m_bar");
      if (why.empty() && !(m_bar_scale > 0.0)) why = "law.m_bar_scale is not > 0";
      break;
    case kADRC: {
      const long n = eso_input.size();
      if (n < 3) why = "law.eso_input has " + std::to_string(n) + " entries, not 3 or more";
      if (why.empty()) why = size(omega_c, "omega_c");
      if (why.empty()) why = entries(eso_transition.rows() * eso_transition.cols(), n * n, "eso_transition");
      if (why.empty()) why = entries(eso_gain.rows() * eso_gain.cols(), p * n, "eso_gain");
      if (why.empty() && eso_gain.rows() != p) why = entries(eso_gain.rows(), p, "eso_gain's rows");
      break;
    }
  }
  return why;
}

long LawSettings::memory_size(long p, long k) const {
  switch (kind) {
    case kSlidingMode:
      return 0;
    case kTimeDelay:
      return 1 + 2 * k;
    case kADRC:
      return 1 + p * eso_input.size() + p * k + p;
    default:
      return p;
  }
}

void Law::reset(int p, int k) {
  memory = Vec::Zero(settings.memory_size(p, k));
  if (settings.kind == LawSettings::kTimeDelay && settings.m_bar.size() == k) memory.tail(k) = settings.m_bar;
}

bool Law::torque_model(const Mat &Mt, const Vec &Ct, const Vec &eta, const Vec &tau_previous) {
  if (settings.kind != LawSettings::kTimeDelay) return false;
  // TimeDelayLaw.torque_model: H_hat = tau(k-1) - M_bar (eta - eta(k-1)) / T, C~ at the first sample
  const long k = eta.size();
  const bool started = memory[0] != 0.0;
  if (!started && settings.m_bar.size() == 0) {  // tde.rule: s mu diag M~, mu = lambda_min(D^-1/2 M~ D^-1/2)
    Mat J(k, k);
    for (long i = 0; i < k; ++i)
      for (long j = 0; j < k; ++j) J(i, j) = Mt(i, j) / std::sqrt(Mt(i, i) * Mt(j, j));
    const double mu = Eigen::SelfAdjointEigenSolver<Mat>(J, Eigen::EigenvaluesOnly).eigenvalues()[0];
    for (long i = 0; i < k; ++i) memory[1 + k + i] = (settings.m_bar_scale * mu) * Mt(i, i);
  }
  M.setZero(k, k);
  H.resize(k);
  for (long i = 0; i < k; ++i) {
    const double m = memory[1 + k + i];
    M(i, i) = m;
    H[i] = started ? tau_previous[i] - m * ((eta[i] - memory[1 + i]) / settings.dt) : Ct[i];
  }
  memory[0] = 1.0;
  memory.segment(1, k) = eta;
  return true;
}

void Law::record(const Eigen::Matrix2d &Phi_v, const Mat &Phi_r, const Vec &phidot_eta, const Mat &Mt,
                 const Vec &Ct) {
  if (settings.kind != LawSettings::kADRC) return;
  // ADRCLaw.record: G = Phi M~^-1, g = Phidot eta - G C~
  const long p = phidot_eta.size(), k = Mt.rows(), n = settings.eso_input.size();
  Mat Phi = Mat::Zero(p, k);
  Phi.topLeftCorner<2, 2>() = Phi_v;
  Phi.bottomRightCorner(Phi_r.rows(), Phi_r.cols()) = Phi_r;
  const Mat G = Mt.llt().solve(Phi.transpose()).transpose();
  const long g_at = 1 + p * n, tail = g_at + p * k;
  for (long i = 0; i < p; ++i) {
    double c = 0.0;
    for (long j = 0; j < k; ++j) memory[g_at + i * k + j] = G(i, j), c += G(i, j) * Ct[j];
    memory[tail + i] = phidot_eta[i] - c;
  }
}

void Law::zeta(const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
               const Vec &tau_previous, Vec &out) {
  const LawSettings &c = settings;
  const long p = y.size();
  out.resize(p);
  switch (c.kind) {
    case LawSettings::kPid:  // PIDLaw.zeta: I += T e (clamped), zeta = yd'' - Kd e' - Kp e - Ki I
      for (long i = 0; i < p; ++i) {
        const double e = y[i] - yd[i];
        memory[i] = std::min(std::max(memory[i] + c.dt * e, -c.integral_limit[i]), c.integral_limit[i]);
        out[i] = yd_ddot[i] - c.kd[i] * (ydot[i] - yd_dot[i]) - c.kp[i] * e - c.ki[i] * memory[i];
      }
      break;
    case LawSettings::kSlidingMode:  // SlidingModeLaw.zeta: yd'' - Lambda e' - K sat(s / phi)
      for (long i = 0; i < p; ++i) {
        const double e_dot = ydot[i] - yd_dot[i];
        const double s = e_dot + c.slope[i] * (y[i] - yd[i]);
        out[i] = yd_ddot[i] - c.slope[i] * e_dot - c.gain[i] * std::min(std::max(s / c.layer[i], -1.0), 1.0);
      }
      break;
    case LawSettings::kSuperTwisting:  // SuperTwistingLaw.zeta: yd'' - Lambda e' - k1 |s|^1/2 sign s + w
      for (long i = 0; i < p; ++i) {
        const double e_dot = ydot[i] - yd_dot[i];
        const double s = e_dot + c.slope[i] * (y[i] - yd[i]);
        const double sign = static_cast<double>((s > 0.0) - (s < 0.0));
        out[i] = yd_ddot[i] - c.slope[i] * e_dot - c.k1[i] * std::sqrt(std::abs(s)) * sign + memory[i];
        memory[i] = memory[i] - (c.k2[i] * c.dt) * sign;
      }
      break;
    case LawSettings::kTimeDelay:  // TimeDelayLaw.zeta: eq. 18
      for (long i = 0; i < p; ++i)
        out[i] = yd_ddot[i] - c.kd[i] * (ydot[i] - yd_dot[i]) - c.kp[i] * (y[i] - yd[i]);
      break;
    case LawSettings::kADRC: {  // ADRCLaw.zeta: predict with v(k-1), correct with y(k), the PD on z minus f
      const long n = c.eso_input.size(), k = tau_previous.size();
      const long g_at = 1 + p * n, tail = g_at + p * k;
      double *z = memory.data() + 1;
      scratch.resize(n);
      const bool started = memory[0] != 0.0;
      for (long i = 0; i < p; ++i) {
        double *zi = z + i * n;
        if (started) {
          double v = 0.0;
          for (long j = 0; j < k; ++j) v += memory[g_at + i * k + j] * tau_previous[j];
          v = v + memory[tail + i];
          for (long a = 0; a < n; ++a) {
            double sum = 0.0;
            for (long b = 0; b < n; ++b) sum += zi[b] * c.eso_transition(a, b);
            scratch[a] = sum + v * c.eso_input[a];
          }
          const double innovation = y[i] - scratch[0];
          for (long a = 0; a < n; ++a) zi[a] = scratch[a] + c.eso_gain(i, a) * innovation;
        } else {
          for (long a = 0; a < n; ++a) zi[a] = 0.0;
          zi[0] = y[i], zi[1] = ydot[i];
        }
        const double w = c.omega_c[i];
        out[i] = yd_ddot[i] + 2.0 * w * (yd_dot[i] - zi[1]) + w * w * (yd[i] - zi[0]) - zi[2];
      }
      memory[0] = 1.0;
      break;
    }
  }
}

}  // namespace mobman
