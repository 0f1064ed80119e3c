// The control laws that replace the PD outer loop (eq. 18) in the
// decoupling controller: PID, the boundary-layer sliding mode and
// super-twisting (mobman_pin/pid.py, mobman_pin/sliding_mode.py;
// docs/design.md, section 18). Each computes zeta (p,) from the outputs and
// their references, in the order of operations of its Python reference.
#pragma once

#include <string>

#include "robot.hpp"

namespace mobman {

/// Everything Python sets of a law (PIDLaw, SlidingModeLaw, SuperTwistingLaw.core_settings).
struct LawSettings {
  enum Kind { kPid, kSlidingMode, kSuperTwisting } kind;
  Vec kp, kd, ki, integral_limit;  // pid: [1/s^2], [1/s], [1/s^3], [m s] (inf: no clamp)
  Vec slope, gain, layer;          // Lambda [1/s] (both sliding modes), K [m/s^2], phi [m/s]
  Vec k1, k2;                      // super-twisting: [m^(1/2)/s^2], [m/s^3]
  double dt;                       // the control period [s] (pid, super-twisting)

  /// Whether the law keeps a memory of p numbers (the integral, w).
  bool has_memory() const { return kind != kSlidingMode; }
  /// "" or what does not fit p outputs (a vector of the kind with another size).
  std::string misfit(long p) const;
};

/// A law with its memory (pid: the integral of e [m s]; super-twisting: w [m/s^2]).
struct Law {
  LawSettings settings;
  Vec memory;

  /// Forget the past (OuterLoop.reset): a memory of zeros, or none.
  void reset(int p);
  /// zeta (p,) [m/s^2] from y, ydot and their references (OuterLoop.zeta).
  void zeta(const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot, Vec &out);
  // A law that changes more than zeta (time-delay estimation: the torque
  // model; an extended state observer: the sample's Phi, M~, C~ after the
  // torque) adds its hook here and its call in Controller::compute, where
  // OuterLoop.torque_model and OuterLoop.record are called in Python.
};

}  // namespace mobman
