// The control laws; see laws.hpp.
#include "laws.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <utility>

namespace mobman {

namespace {

/// "" or "law.<name> has <size> entries, not <expected>".
std::string entries(long size, long expected, const char *name) {
  if (size == expected) return "";
  return std::string("law.") + name + " has " + std::to_string(size) + " entries, not " + std::to_string(expected);
}

/// The first of the vectors that does not have p entries ("" when all do).
std::string each_has(long p, std::initializer_list<std::pair<const Vec *, const char *>> vectors) {
  for (auto [v, name] : vectors)
    if (std::string why = entries(v->size(), p, name); !why.empty()) return why;
  return "";
}

/// "" or why dt is not a control period.
std::string period(double dt) { return dt > 0.0 ? "" : "law.dt is not a positive control period"; }

/// The first reason that is not "".
std::string first(std::initializer_list<std::string> reasons) {
  for (const std::string &why : reasons)
    if (!why.empty()) return why;
  return "";
}

}  // namespace

std::string misfit(const LawSettings &settings, long p, long k) {
  return std::visit([&](const auto &law) { return law.misfit(p, k); }, settings);
}

// PIDLaw.zeta: I += T e (clamped), zeta = yd'' - Kd e' - Kp e - Ki I

std::string PIDLaw::misfit(long p, long) const {
  return first({each_has(p, {{&kp, "kp"}, {&kd, "kd"}, {&ki, "ki"}, {&integral_limit, "integral_limit"}}), period(dt)});
}

void PIDLaw::zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
                  const Vec &, Vec &out) const {
  const long p = y.size();
  out.resize(p);
  for (long i = 0; i < p; ++i) {
    const double e = y[i] - yd[i];
    m.memory[i] = std::min(std::max(m.memory[i] + dt * e, -integral_limit[i]), integral_limit[i]);
    out[i] = yd_ddot[i] - kd[i] * (ydot[i] - yd_dot[i]) - kp[i] * e - ki[i] * m.memory[i];
  }
}

// SlidingModeLaw.zeta: yd'' - Lambda e' - K sat(s / phi)

std::string SlidingModeLaw::misfit(long p, long) const {
  return each_has(p, {{&slope, "slope"}, {&gain, "gain"}, {&layer, "layer"}});
}

void SlidingModeLaw::zeta(LawMemory &, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot,
                          const Vec &yd_ddot, const Vec &, Vec &out) const {
  const long p = y.size();
  out.resize(p);
  for (long i = 0; i < p; ++i) {
    const double e_dot = ydot[i] - yd_dot[i];
    const double s = e_dot + slope[i] * (y[i] - yd[i]);
    out[i] = yd_ddot[i] - slope[i] * e_dot - gain[i] * std::min(std::max(s / layer[i], -1.0), 1.0);
  }
}

// SuperTwistingLaw.zeta: yd'' - Lambda e' - k1 |s|^1/2 sign s + w, then w -= k2 T sign s

std::string SuperTwistingLaw::misfit(long p, long) const {
  return first({each_has(p, {{&slope, "slope"}, {&k1, "k1"}, {&k2, "k2"}}), period(dt)});
}

void SuperTwistingLaw::zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot,
                            const Vec &yd_ddot, const Vec &, Vec &out) const {
  const long p = y.size();
  out.resize(p);
  for (long i = 0; i < p; ++i) {
    const double e_dot = ydot[i] - yd_dot[i];
    const double s = e_dot + slope[i] * (y[i] - yd[i]);
    const double sign = static_cast<double>((s > 0.0) - (s < 0.0));
    out[i] = yd_ddot[i] - slope[i] * e_dot - k1[i] * std::sqrt(std::abs(s)) * sign + m.memory[i];
    m.memory[i] = m.memory[i] - (k2[i] * dt) * sign;
  }
}

// TimeDelayLaw: eq. 18's zeta; the torque formed with (M_bar, H_hat)

std::string TimeDelayLaw::misfit(long p, long k) const {
  return first({each_has(p, {{&kp, "kp"}, {&kd, "kd"}}), m_bar.size() != 0 ? entries(m_bar.size(), k, "m_bar") : "",
                m_bar_scale > 0.0 ? "" : "law.m_bar_scale is not > 0", period(dt)});
}

void TimeDelayLaw::start(LawMemory &m, long k) const {
  if (m_bar.size() == k) m.memory.tail(k) = m_bar;
}

bool TimeDelayLaw::torque_model(LawMemory &m, const Mat &Mt, const Vec &Ct, const Vec &eta,
                                const Vec &tau_previous) const {
  // TimeDelayLaw.torque_model: H_hat = tau(k-1) - M_bar (eta - eta(k-1)) / T, C~ at the first sample
  const long k = eta.size();
  Vec &memory = m.memory;
  const bool started = memory[0] != 0.0;
  if (!started && m_bar.size() == 0) {  // tde.rule: s mu diag M~, mu = lambda_min(D^-1/2 M~ D^-1/2)
    Mat J(k, k);
    for (long i = 0; i < k; ++i)
      for (long j = 0; j < k; ++j) J(i, j) = Mt(i, j) / std::sqrt(Mt(i, i) * Mt(j, j));
    const double mu = Eigen::SelfAdjointEigenSolver<Mat>(J, Eigen::EigenvaluesOnly).eigenvalues()[0];
    for (long i = 0; i < k; ++i) memory[1 + k + i] = (m_bar_scale * mu) * Mt(i, i);
  }
  m.M.setZero(k, k);
  m.H.resize(k);
  for (long i = 0; i < k; ++i) {
    const double mass = memory[1 + k + i];
    m.M(i, i) = mass;
    m.H[i] = started ? tau_previous[i] - mass * ((eta[i] - memory[1 + i]) / dt) : Ct[i];
  }
  memory[0] = 1.0;
  memory.segment(1, k) = eta;
  return true;
}

void TimeDelayLaw::zeta(LawMemory &, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot,
                        const Vec &yd_ddot, const Vec &, Vec &out) const {
  const long p = y.size();
  out.resize(p);
  for (long i = 0; i < p; ++i) out[i] = yd_ddot[i] - kd[i] * (ydot[i] - yd_dot[i]) - kp[i] * (y[i] - yd[i]);  // eq. 18
}

// ADRCLaw: predict with v(k-1), correct with y(k), the PD on z minus f

std::string ADRCLaw::misfit(long p, long) const {
  const long n = eso_input.size();
  if (n < 3) return "law.eso_input has " + std::to_string(n) + " entries, not 3 or more";
  return first({each_has(p, {{&omega_c, "omega_c"}}),
                entries(eso_transition.rows() * eso_transition.cols(), n * n, "eso_transition"),
                entries(eso_gain.rows() * eso_gain.cols(), p * n, "eso_gain"),
                entries(eso_gain.rows(), p, "eso_gain's rows"), period(dt)});
}

void ADRCLaw::record(LawMemory &m, const Eigen::Matrix2d &Phi_v, const Mat &Phi_r, const Vec &phidot_eta,
                     const Mat &Mt, const Vec &Ct) const {
  // ADRCLaw.record: G = Phi M~^-1, g = Phidot eta - G C~
  const long p = phidot_eta.size(), k = Mt.rows(), n = eso_input.size();
  Mat Phi = Mat::Zero(p, k);
  Phi.topLeftCorner<2, 2>() = Phi_v;
  Phi.bottomRightCorner(Phi_r.rows(), Phi_r.cols()) = Phi_r;
  const Mat G = Mt.llt().solve(Phi.transpose()).transpose();
  const long g_at = 1 + p * n, tail = g_at + p * k;
  for (long i = 0; i < p; ++i) {
    double c = 0.0;
    for (long j = 0; j < k; ++j) m.memory[g_at + i * k + j] = G(i, j), c += G(i, j) * Ct[j];
    m.memory[tail + i] = phidot_eta[i] - c;
  }
}

void ADRCLaw::zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
                   const Vec &tau_previous, Vec &out) const {
  const long p = y.size();
  out.resize(p);
  const long n = eso_input.size(), k = tau_previous.size();
  const long g_at = 1 + p * n, tail = g_at + p * k;
  Vec &memory = m.memory;
  double *z = memory.data() + 1;
  m.scratch.resize(n);
  const bool started = memory[0] != 0.0;
  for (long i = 0; i < p; ++i) {
    double *zi = z + i * n;
    if (started) {
      double v = 0.0;
      for (long j = 0; j < k; ++j) v += memory[g_at + i * k + j] * tau_previous[j];
      v = v + memory[tail + i];
      for (long a = 0; a < n; ++a) {
        double sum = 0.0;
        for (long b = 0; b < n; ++b) sum += zi[b] * eso_transition(a, b);
        m.scratch[a] = sum + v * eso_input[a];
      }
      const double innovation = y[i] - m.scratch[0];
      for (long a = 0; a < n; ++a) zi[a] = m.scratch[a] + eso_gain(i, a) * innovation;
    } else {
      for (long a = 0; a < n; ++a) zi[a] = 0.0;
      zi[0] = y[i], zi[1] = ydot[i];
    }
    const double w = omega_c[i];
    out[i] = yd_ddot[i] + 2.0 * w * (yd_dot[i] - zi[1]) + w * w * (yd[i] - zi[0]) - zi[2];
  }
  memory[0] = 1.0;
}

}  // namespace mobman
