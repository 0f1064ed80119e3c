// A physical robot's loop: sensors, actuators, friction
// (mobman_pin/sim/sensing.py, actuation.py, friction.py). The random numbers are
// drawn in Python, by the same generator in the same order, and passed in
// as a table: one row per reading, a table for each window of samples.
#pragma once

#include <cmath>
#include <vector>

#include "robot.hpp"
#include "signals.hpp"

namespace mobman {

/// Encoders, a filtered velocity estimate, noise, odometry or an external
/// pose sensor, and a delay line (mobman_pin/sim/sensing.py, SensorModel).
struct Sensors {
  // settings, (k,) unless said
  Eigen::Array<bool, Eigen::Dynamic, 1> quantized, continuous;
  Vec step, divisor;                 // quantization step [rad]; the divisor (the step, or 1)
  Vec position_noise, velocity_noise;
  bool any_position_noise = false, any_velocity_noise = false;  // derived here from the noise levels
  bool external;
  Vec3 pose_noise;
  double filter_blend, dt;
  double small_rotation;  // |dphi| [rad] below which odometry's arc is a series (mobman_pin/sim/sensing.py)
  Eigen::Matrix<double, 3, 2> twist;  // wheel increments -> body displacement of B
  // (readings, m) N(0, 1) draws for the readings of the recording's window
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> noise;
  // state
  Vec wrapped, angles_true, angles, rates;
  Vec3 pose;
  std::vector<Vec> line_q, line_eta;  // ring buffer of delay + 1 readings
  int line_head = 0;                  // index of the oldest
  long reading = 0;                   // next noise row

  // configuration from (pose, angles): the caller's function
  template<typename Configure>
  void measure(const Vec &joint_positions, const Vec3 &true_pose, Configure &&configure) {
    const int k = static_cast<int>(joint_positions.size());
    for (int i = 0; i < k; ++i) {
      double step_i = joint_positions[i] - wrapped[i];
      if (continuous[i]) {
        double r = std::fmod(step_i + kPi, 2.0 * kPi);
        if (r < 0.0) r += 2.0 * kPi;
        step_i = r - kPi;
        angles_true[i] += step_i;
      } else {
        angles_true[i] = joint_positions[i];
      }
    }
    wrapped = joint_positions;
    const Vec previous = angles;
    const double *z = noise.size() ? noise.row(reading).data() : nullptr;
    int used = 0;
    read(z, used);
    for (int i = 0; i < k; ++i) {
      const double raw = (angles[i] - previous[i]) / dt;
      rates[i] = filter_blend == 1.0 ? raw : rates[i] + filter_blend * (raw - rates[i]);
    }
    Vec seen_rates = rates;
    if (any_velocity_noise) {
      for (int i = 0; i < k; ++i) seen_rates[i] = rates[i] + velocity_noise[i] * z[used + i];
      used += k;
    }
    if (external) {
      for (int i = 0; i < 3; ++i) pose[i] = true_pose[i] + pose_noise[i] * z[used + i];
    } else {
      Eigen::Vector2d wheel_steps(angles[0] - previous[0], angles[1] - previous[1]);
      compose(twist * wheel_steps);
    }
    ++reading;
    const int depth = static_cast<int>(line_q.size());
    line_q[line_head] = configure(pose, angles);  // the oldest slot takes the newest reading
    line_eta[line_head] = seen_rates;
    line_head = (line_head + 1) % depth;
  }
  const Vec &seen_q() const { return line_q[line_head]; }
  const Vec &seen_eta() const { return line_eta[line_head]; }

  /// Encoder readings of the true angles (the first `used` noise entries of z).
  void read(const double *z, int &used) {
    const int k = static_cast<int>(angles_true.size());
    for (int i = 0; i < k; ++i)
      angles[i] = quantized[i] ? std::nearbyint(angles_true[i] / divisor[i]) * step[i] : angles_true[i];
    if (any_position_noise) {
      for (int i = 0; i < k; ++i) angles[i] = angles[i] + position_noise[i] * z[i];
      used += k;
    }
  }

  /// pose composed with the SE(2) exponential of a body increment.
  void compose(const Vec3 &increment) {
    const double dx = increment[0], dy = increment[1], dphi = increment[2];
    double ax, ay;
    if (std::abs(dphi) < small_rotation) {
      ax = dx - 0.5 * dphi * dy, ay = dy + 0.5 * dphi * dx;
    } else {
      const double s = std::sin(dphi), c = std::cos(dphi);
      ax = (s * dx - (1.0 - c) * dy) / dphi, ay = ((1.0 - c) * dx + s * dy) / dphi;
    }
    const double cp = std::cos(pose[2]), sp = std::sin(pose[2]);
    pose = Vec3(pose[0] + cp * ax - sp * ay, pose[1] + sp * ax + cp * ay, pose[2] + dphi);
  }
};

/// A first-order lag sampled exactly, then saturation (mobman_pin/sim/actuation.py).
struct Actuators {
  Vec limits;           // [N m], inf where none
  double blend;         // 1 - exp(-T / t_a), 1 for no lag
  Vec lagged;

  void apply(const Vec &commanded, Vec &applied) {
    lagged = blend == 1.0 ? commanded : Vec(lagged + blend * (commanded - lagged));
    applied = lagged.cwiseMax(-limits).cwiseMin(limits);
  }
};

/// Viscous and smooth Coulomb friction, -(b eta + F tanh(eta / w_s)) (mobman_pin/sim/friction.py).
struct Friction {
  Vec viscous, coulomb;  // [N m s/rad], [N m]
  double smoothing_speed;  // [rad/s]

  void torque(const Vec &eta, Vec &out) const {
    out = -(viscous.array() * eta.array() + coulomb.array() * (eta.array() / smoothing_speed).tanh()).matrix();
  }
};

}  // namespace mobman
