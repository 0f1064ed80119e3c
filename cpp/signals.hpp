// Functions of time: the disturbances and references the package ships
// (mobman_pin/sim/disturbances.py, mobman_pin/control/references.py), computed in the
// same order of operations as the Python reference.
#pragma once

#include <cmath>
#include <vector>

namespace mobman {

/// pi, to the last bit of a double.
constexpr double kPi = 3.14159265358979323846;

/// One disturbance of a sum: Vibratory (sum of sines) or Impact (pulses, the
/// first pulse that covers t counts).
struct DisturbancePart {
  enum Kind { kSines, kPulses } kind;
  std::vector<double> amplitudes, frequencies, phases;  // sines: [N m], [Hz], [rad]
  std::vector<double> instants;                         // pulses: starts [s]
  double amplitude, duration;                           // [N m], [s]
  bool half_sine;                                       // else a rectangle

  double operator()(double t) const {
    if (kind == kSines) {
      double sum = 0.0;
      for (std::size_t i = 0; i < amplitudes.size(); ++i)
        sum += amplitudes[i] * std::sin(2.0 * kPi * frequencies[i] * t + phases[i]);
      return sum;
    }
    for (double start : instants) {
      const double s = (t - start) / duration;
      if (0.0 <= s && s < 1.0) return amplitude * (half_sine ? std::sin(kPi * s) : 1.0);
    }
    return 0.0;
  }
};

/// d(t) [N m], the same on every actuated joint: the sum of its parts
/// (none: no disturbance).
struct Disturbance {
  std::vector<DisturbancePart> parts;
  bool none() const { return parts.empty(); }
  double operator()(double t) const {
    double sum = 0.0;
    for (const auto &part : parts) sum += part(t);
    return sum;
  }
};

/// y1's reference in the world plane: position, velocity, acceleration.
struct PlanarReference {
  enum Kind { kCircle, kFigureEight, kLine } kind;
  double center[2], radius, rate, phase;  // circle [m], [m], [rad/s], [rad]
  double size;                            // figure eight [m] (and its rate)
  double start[2], velocity[2];           // line [m], [m/s]

  void operator()(double t, double p[2], double v[2], double a[2]) const {
    if (kind == kCircle) {
      const double w = rate, angle = rate * t + phase, c = std::cos(angle), s = std::sin(angle), r = radius;
      p[0] = center[0] + r * c, p[1] = center[1] + r * s;
      v[0] = -r * w * s, v[1] = r * w * c;
      a[0] = -r * w * w * c, a[1] = -r * w * w * s;
    } else if (kind == kFigureEight) {
      const double w = rate, A = size;
      const double s = std::sin(w * t), c = std::cos(w * t), s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
      p[0] = center[0] + A * s, p[1] = center[1] + 0.5 * A * s2;
      v[0] = A * w * c, v[1] = A * w * c2;
      a[0] = -A * w * w * s, a[1] = -2.0 * A * w * w * s2;
    } else {
      for (int i = 0; i < 2; ++i) p[i] = start[i] + velocity[i] * t, v[i] = velocity[i], a[i] = 0.0;
    }
  }
};

/// y2's reference relative to o* in B: held at zero, or a circle in a plane.
struct ArmReference {
  bool hold;
  double radius, rate, phase;  // [m], [rad/s], [rad]
  int first, second;           // the plane's rows

  /// Writes `rows` entries of p, v, a (zero but for the circle's plane).
  void operator()(double t, int rows, double *p, double *v, double *a) const {
    for (int i = 0; i < rows; ++i) p[i] = v[i] = a[i] = 0.0;
    if (hold) return;
    const double w = rate, angle = rate * t + phase, r = radius, c = std::cos(angle), s = std::sin(angle);
    p[first] = r * c, p[second] = r * s;
    v[first] = -r * w * s, v[second] = r * w * c;
    a[first] = -r * w * w * c, a[second] = -r * w * w * s;
  }
};

}  // namespace mobman
