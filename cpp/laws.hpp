// The control laws that replace the PD outer loop (eq. 18) in the
// decoupling controller: PID, the boundary-layer sliding mode,
// super-twisting, time-delay estimation and ADRC (mobman_pin/control/laws/pid.py,
// sliding_mode.py, tde.py, adrc.py; docs/design.md, section 18). Each law is
// one struct of its settings, named as its Python reference and bound under
// that name, with the hooks it uses; LawSettings is the variant of them all.
// Each computes zeta (p,) from the outputs and their references, in the
// order of operations of its Python reference.
//
// Adding a law here: its struct (settings, `misfit`, `memory_size`, `zeta`,
// and `start`, `torque_model` or `record` if it has them), one member of the
// LawSettings variant, its zeta in laws.cpp, and its binding in bindings.cpp
// (bind_law<...>).
#pragma once

#include <string>
#include <variant>

#include "robot.hpp"

namespace mobman {

/// What a law keeps between samples: its memory (the Python law's state, a
/// flat array) and the torque model it forms (tde).
struct LawMemory {
  Vec memory;
  Mat M;      // tde: M_bar (k, k) [kg m^2] of the last torque model
  Vec H;      // tde: H_hat (k,) [N m]
  Vec scratch;
};

/// The hooks of OuterLoop a law leaves as they are: no start after the memory
/// of zeros, the torque formed with (M~, C~), nothing recorded. Every law
/// also has zeta(memory, y, ydot, yd, yd', yd'', the torque held over the
/// last period, out), misfit(p, k) and memory_size(p, k).
struct LawDefaults {
  void start(LawMemory &, long) const {}
  bool torque_model(LawMemory &, const Mat &, const Vec &, const Vec &, const Vec &) const { return false; }
  void record(LawMemory &, const Eigen::Matrix2d &, const Mat &, const Vec &, const Mat &, const Vec &) const {}
};

/// PIDLaw: I += T e (clamped), zeta = yd'' - Kd e' - Kp e - Ki I; memory: I (p,) [m s].
struct PIDLaw : LawDefaults {
  Vec kp, kd, ki, integral_limit;  // [1/s^2], [1/s], [1/s^3], [m s] (inf: no clamp)
  double dt = 0.0;                 // the control period [s]
  std::string misfit(long p, long k) const;
  long memory_size(long p, long) const { return p; }
  void zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out) const;
};

/// SlidingModeLaw: zeta = yd'' - Lambda e' - K sat(s / phi); no memory.
struct SlidingModeLaw : LawDefaults {
  Vec slope, gain, layer;  // Lambda [1/s], K [m/s^2], phi [m/s]
  std::string misfit(long p, long k) const;
  long memory_size(long, long) const { return 0; }
  void zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out) const;
};

/// SuperTwistingLaw: zeta = yd'' - Lambda e' - k1 |s|^1/2 sign s + w; memory: w (p,) [m/s^2].
struct SuperTwistingLaw : LawDefaults {
  Vec slope, k1, k2;  // Lambda [1/s], [m^(1/2)/s^2], [m/s^3]
  double dt = 0.0;    // the control period [s]
  std::string misfit(long p, long k) const;
  long memory_size(long p, long) const { return p; }
  void zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out) const;
};

/// TimeDelayLaw: eq. 18's zeta with the torque formed by (M_bar, H_hat);
/// memory: (started, eta(k-1) (k,), M_bar's diagonal (k,)).
struct TimeDelayLaw : LawDefaults {
  Vec kp, kd;               // [1/s^2], [1/s]
  Vec m_bar;                // M_bar's diagonal (k,) [kg m^2]; empty: the rule
  double m_bar_scale = 0.0; // the rule's s (M_bar = s mu diag M~ at the first sample) [-]
  double dt = 0.0;          // the control period [s]
  std::string misfit(long p, long k) const;
  long memory_size(long, long k) const { return 1 + 2 * k; }
  /// M_bar's diagonal as given into the memory.
  void start(LawMemory &m, long k) const;
  /// H_hat = tau(k-1) - M_bar (eta - eta(k-1)) / T (C~ at the first sample).
  bool torque_model(LawMemory &m, const Mat &Mt, const Vec &Ct, const Vec &eta, const Vec &tau_previous) const;
  void zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out) const;
};

/// ADRCLaw: an extended state observer per output, the PD on its state minus
/// its estimate f; memory: (started, z (p, n), G (p, k), g (p,)), row by row.
struct ADRCLaw : LawDefaults {
  Vec omega_c;         // the controller's bandwidth (p,) [rad/s]
  Mat eso_transition;  // Phi_d (n, n) of the observer's chain
  Vec eso_input;       // Gamma (n,)
  Mat eso_gain;        // the current estimator's L (p, n)
  double dt = 0.0;     // the control period [s]
  std::string misfit(long p, long k) const;
  long memory_size(long p, long k) const { return 1 + p * eso_input.size() + p * k + p; }
  /// G = Phi M~^-1, g = Phidot eta - G C~ once the torque is formed.
  void record(LawMemory &m, const Eigen::Matrix2d &Phi_v, const Mat &Phi_r, const Vec &phidot_eta, const Mat &Mt,
              const Vec &Ct) const;
  void zeta(LawMemory &m, const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out) const;
};

/// Everything Python sets of a law: one of the laws' settings (their
/// Python twins' core_settings).
using LawSettings = std::variant<PIDLaw, SlidingModeLaw, SuperTwistingLaw, TimeDelayLaw, ADRCLaw>;

/// "" or what of the law does not fit p outputs and k joints (a field of
/// another size, a control period that is not positive).
std::string misfit(const LawSettings &settings, long p, long k);

/// A law with its memory (OuterLoop's state).
struct Law : LawMemory {
  LawSettings settings;

  /// Forget the past (OuterLoop.reset): a memory of zeros (tde: M_bar's
  /// diagonal as given), or none.
  void reset(long p, long k) {
    std::visit([&](const auto &law) { memory = Vec::Zero(law.memory_size(p, k)), law.start(*this, k); }, settings);
  }
  /// zeta (p,) [m/s^2] from y, ydot, their references and the torque held
  /// over the last period (OuterLoop.zeta).
  void zeta(const Vec &y, const Vec &ydot, const Vec &yd, const Vec &yd_dot, const Vec &yd_ddot,
            const Vec &tau_previous, Vec &out) {
    std::visit([&](const auto &law) { law.zeta(*this, y, ydot, yd, yd_dot, yd_ddot, tau_previous, out); }, settings);
  }
  /// OuterLoop.torque_model: false to keep (M~, C~); true when the torque is
  /// formed with (M, H) instead (tde).
  bool torque_model(const Mat &Mt, const Vec &Ct, const Vec &eta, const Vec &tau_previous) {
    return std::visit([&](const auto &law) { return law.torque_model(*this, Mt, Ct, eta, tau_previous); }, settings);
  }
  /// OuterLoop.record: the sample's Phi blocks, Phidot eta, M~ and C~ once
  /// the torque is formed (adrc: G = Phi M~^-1, g = Phidot eta - G C~).
  void record(const Eigen::Matrix2d &Phi_v, const Mat &Phi_r, const Vec &phidot_eta, const Mat &Mt, const Vec &Ct) {
    std::visit([&](const auto &law) { law.record(*this, Phi_v, Phi_r, phidot_eta, Mt, Ct); }, settings);
  }
};

}  // namespace mobman
