// The closed loop: the plant's reduced dynamics integrated by RKMK4 under
// the sampled controller, with the physical robot's sensors, actuators and
// friction, written into the caller's arrays (mobman_pin/sim/rolling.py).
#pragma once

#include <memory>
#include <string>

#include "control.hpp"
#include "physical.hpp"
#include "signals.hpp"

namespace mobman {

/// The simulated robot: eq. 5, etadot = M~^-1 (torque - C~), on its own model.
struct Plant {
  const Robot *robot = nullptr;
  Reduction reduction;
  RobotDataPtr data;
  Mat Mt;  // S^T M S
  Vec v, Ct, rhs;

  /// [v = S eta (nv,), etadot (k,)] stacked.
  void derivative(const Vec &q, const Vec &eta, const Vec &torque, Vec &out);
};

/// The SE(2) pull-back of an RKMK4 stage velocity (mobman_pin/model/integrators.py, se2_pull_back).
/// Below |step[2]| = series_switch [rad] the series form (mobman_pin/model/integrators.py).
void se2_pull_back(const Vec &step, Vec &v, double series_switch);

/// The run's timing (mobman_pin/sim/rolling.py) and the integrator's series switch.
struct Timing {
  double dt_control, dt_plant;  // [s]
  int substeps;                 // plant steps per control period
  long n_samples;
  double blow_up_speed;         // [rad/s] (mobman_pin/results/failures.py)
  double series_switch;         // [rad] (mobman_pin/model/integrators.py)
};

/// The names of the series Recording writes, in the order set_window takes
/// them (mobman_pin/results/result.py, SERIES, checks it).
inline const char *const kSeries[] = {"t", "q", "eta", "tau", "d", "d_hat", "y", "y_des", "ee", "ee_des",
                                      "tau_commanded", "friction", "q_measured", "eta_measured"};

/// Row-major views of the caller's (numpy) arrays: one row per sample of the
/// window [first, first + rows) of samples they hold.
struct Recording {
  double *t = nullptr, *q = nullptr, *eta = nullptr, *tau = nullptr, *tau_commanded = nullptr;
  double *friction = nullptr, *q_measured = nullptr, *eta_measured = nullptr, *d = nullptr;
  double *d_hat = nullptr, *ee = nullptr, *ee_des = nullptr, *y = nullptr, *y_des = nullptr;
  double *qp_active = nullptr, *qp_deficit = nullptr;  // the torque QP's (k and 2 wide), set apart
  long first = 0, rows = 0;
};

/// A policy outside the core (a Python callable, cpp/bindings.cpp), called
/// once per control sample in place of the controller; it fills step.tau
/// (k,) and says which of y, y_des, ee_des and d_hat it gave.
struct ExternalPolicy {
  virtual ~ExternalPolicy() = default;
  virtual void compute(double t, const Vec &q, const Vec &eta, ControlStep &step) = 0;
  virtual void applied(const Vec &tau) = 0;  // observe_applied, when the policy has it
  bool has_y = false, has_y_des = false, has_d_hat = false;
  int ee_des_size = 0;  // entries of step.ee_des it gave
  long outputs = 0;     // columns of the recording's y and y_des (0: not allocated yet)
};

class Simulation {
public:
  enum Status { kRunning, kCompleted, kDiverged, kBadTorque, kSingular };

  Plant plant;
  Controller controller;
  Disturbance disturbance;
  std::unique_ptr<Sensors> sensors;
  std::unique_ptr<Actuators> actuators;
  std::unique_ptr<Friction> friction;
  std::unique_ptr<ExternalPolicy> policy;  // set: it runs instead of the controller
  Recording recording;
  Timing timing;

  // progress, read by the caller between calls of advance
  long samples = 0;   // stored so far
  Vec q, eta;         // the plant's state at the next sample (or where it stopped)
  Vec bad_tau;        // kBadTorque: the torque the controller returned
  double condition = 0.0, failed_at = 0.0;  // kSingular: cond(Phi_r); t [s] of a failure
  Vec failed_q;       // kSingular: the configuration the controller saw

  void start(const Vec &q0, const Vec &eta0);
  /// Runs until the run ends, the recording's window is full (the caller
  /// then gives the next one) or `budget` seconds of wall time pass; the
  /// clock is read after every plant step, so a long control period is
  /// left and resumed in the middle.
  Status advance(double budget);

private:
  int substep_ = 0;  // plant steps done of the current control period (0: at a sample)
  Vec held_, commanded_, friction_now_, stage_torque_;
  Vec k1_, k2_, k3_, k4_, z_, q_stage_, eta_stage_;  // RKMK4 scratch
  ControlStep step_;
  /// Controls and records the next sample: kRunning, or how the run ends there.
  Status sample();
  void rkmk4(double t, double h);
  void dynamics(double t, const Vec &q, const Vec &eta, Vec &out);
  void store(long i, double t, const Vec &seen_q, const Vec &seen_eta);
};

}  // namespace mobman
