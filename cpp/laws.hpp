// The control laws that replace the PD outer loop (eq. 18) in the
// decoupling controller: PID, the boundary-layer sliding mode,
// super-twisting, time-delay estimation and ADRC (mobman_pin/control/laws/pid.py,
// mobman_pin/control/laws/sliding_mode.py, mobman_pin/control/laws/tde.py, mobman_pin/control/laws/adrc.py;
// docs/design.md, section 18). Each computes zeta (p,) from the outputs and
// their references, in the order of operations of its Python reference.
#pragma once

#include <string>

#include "robot.hpp"

namespace mobman {

/// Everything Python sets of a law (PIDLaw, SlidingModeLaw, SuperTwistingLaw,
/// TimeDelayLaw, ADRCLaw.core_settings).
struct LawSettings {
  enum Kind { kPid, kSlidingMode, kSuperTwisting, kTimeDelay, kADRC } kind;
  Vec kp, kd, ki, integral_limit;  // pid, tde (kp, kd): [1/s^2], [1/s], [1/s^3], [m s] (inf: no clamp)
  Vec slope, gain, layer;          // Lambda [1/s] (both sliding modes), K [m/s^2], phi [m/s]
  Vec k1, k2;                      // super-twisting: [m^(1/2)/s^2], [m/s^3]
  Vec m_bar;                       // tde: M_bar's diagonal (k,) [kg m^2]; empty: the rule
  double m_bar_scale = 0.0;        // tde: the rule's s (M_bar = s mu diag M~ at the first sample) [-]
  Vec omega_c;                     // adrc: the controller's bandwidth (p,) [rad/s]
  Mat eso_transition;              // adrc: Phi_d (n, n) of the observer's chain
  Vec eso_input;                   // adrc: Gamma (n,)
  Mat eso_gain;                    // adrc: the current estimator's L (p, n)
  double dt;                       // the control period [s] (pid, super-twisting, tde, adrc)

  /// Whether the law keeps a memory (the integral, w, eta(k-1), the observer).
  bool has_memory() const { return kind != kSlidingMode; }
  /// "" or what does not fit p outputs and k joints (a field of the kind with another size).
  std::string misfit(long p, long k) const;
  /// The memory's size for p outputs and k joints.
  long memory_size(long p, long k) const;
};

/// A law with its memory (pid: the integral of e [m s]; super-twisting: w
/// [m/s^2]; tde: (started, eta(k-1), M_bar's diagonal); adrc: (started, z
/// (p, n), G (p, k), g (p,)), matrices row by row, as the Python law's state).
struct Law {
  LawSettings settings;
  Vec memory;
  Mat M;      // tde: M_bar (k, k) [kg m^2] of the last torque model
  Vec H;      // tde: H_hat (k,) [N m]
  Vec scratch;

  /// Forget the past (OuterLoop.reset): a memory of zeros (tde: M_bar's
  /// diagonal as given), or none.
  void reset(int p, int k);
  /// zeta (p,) [m/s^2] from y, ydot, their references and the torque held
  /// over the last period (OuterLoop.zeta).
  void zeta(const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out);
  /// OuterLoop.torque_model: false to keep (M~, C~); true when the torque is
  /// formed with (M, H) instead (tde).
  bool torque_model(const Mat &Mt, const Vec &Ct, const Vec &eta, const Vec &tau_previous);
  /// OuterLoop.record: the sample's Phi blocks, Phidot eta, M~ and C~ once
  /// the torque is formed (adrc: G = Phi M~^-1, g = Phidot eta - G C~).
  void record(const Eigen::Matrix2d &Phi_v, const Mat &Phi_r, const Vec &phidot_eta, const Mat &Mt, const Vec &Ct);
};

}  // namespace mobman
