// The control laws; see laws.hpp.
#include "laws.hpp"

#include <algorithm>
#include <cmath>

namespace mobman {

std::string LawSettings::misfit(long p) const {
  auto size = [p](const Vec &v, const char *name) -> std::string {
    if (v.size() == p) return "";
    return std::string("law.") + name + " has " + std::to_string(v.size()) + " entries, not " + std::to_string(p);
  };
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
  }
  return why;
}

void Law::reset(int p) { memory = settings.has_memory() ? Vec::Zero(p) : Vec(); }

void Law::zeta(const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot, Vec &out) {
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
  }
}

}  // namespace mobman
