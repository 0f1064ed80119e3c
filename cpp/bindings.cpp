// Python bindings of the compiled core (nanobind): mobman_pin._core.
//
// Python builds everything (mobman_pin/compiled/bridge.py) and fills the bound settings
// structs below field by field (typed: a wrong type is refused by the
// binding, a missing or unknown field by core.py); window by window, it
// hands over the arrays the run is recorded into, in the order of kSeries,
// and the sensors' noise. advance() runs for a slice of wall time (or until
// the window is full) and returns, so Ctrl-C and SIGTERM are handled by
// Python between slices.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/unique_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/variant.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <stdexcept>

#include "qp.hpp"
#include "simulation.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace mobman;

namespace {

using Flags = Eigen::Array<bool, Eigen::Dynamic, 1>;

/// A flag array read and written as integers (0: false).
template<typename T> void def_flags(nb::class_<T> &cls, const char *name, Flags T::*member) {
  cls.def_prop_rw(
    name, [member](const T &self) -> Eigen::VectorXi { return (self.*member).template cast<int>(); },
    [member](T &self, const Eigen::VectorXi &value) { self.*member = value.array() != 0; });
}

/// A two-number array (x, y) [m] or [m/s].
template<typename T> void def_pair(nb::class_<T> &cls, const char *name, double (T::*member)[2]) {
  cls.def_prop_rw(
    name, [member](const T &self) { return Eigen::Vector2d((self.*member)[0], (self.*member)[1]); },
    [member](T &self, const Eigen::Vector2d &value) { (self.*member)[0] = value[0], (self.*member)[1] = value[1]; });
}

void setup_controller(Controller &c, const Robot &nominal, const ControllerSettings &d, const Reduction &reduction) {
  c.robot = &nominal;
  c.reduction = reduction;
  c.outputs = d.outputs;
  c.reference = d.reference;
  c.arm_reference = d.arm_reference;
  c.kp = d.kp, c.kd = d.kd;
  c.redundancy = d.redundancy;
  c.observe_applied = d.observe_applied;
  if (d.observer) {
    auto observer = std::make_unique<Observer>(*d.observer);
    observer->reset(reduction.k());
    c.observer = std::move(observer);
  }
  if (d.qp) {
    if (d.qp->tau_min.size() != reduction.k() || d.qp->p != d.outputs.p() ||
        d.qp->redundant == d.outputs.square(reduction.k() - 2))
      throw std::invalid_argument("the controller's qp does not fit its joints and outputs");
    c.qp = std::make_unique<TorqueQP>(*d.qp);
  }
  if (d.law) {
    c.law = std::make_unique<Law>();
    c.law->settings = *d.law;
    c.law->reset(d.outputs.p(), reduction.k());
  }
}

/// The law's memory (empty without one, or for a law without memory).
Vec law_state(const Controller &c) { return c.law ? c.law->memory : Vec(); }

/// Take a Python law's memory (OuterLoop.state).
void set_law_state(Controller &c, const Vec &memory) {
  const long size = c.law ? c.law->memory.size() : 0;
  if (memory.size() != size)
    throw std::invalid_argument("the law's state has " + std::to_string(memory.size()) + " entries, not " +
                                std::to_string(size));
  if (c.law) c.law->memory = memory;
}

std::unique_ptr<Sensors> make_sensors(const Sensors &settings, int k) {
  auto s = std::make_unique<Sensors>(settings);
  s->any_position_noise = s->position_noise.any();
  s->any_velocity_noise = s->velocity_noise.any();
  s->line_head = 0, s->reading = 0;
  if (s->line_q.empty() || s->line_q.size() != s->line_eta.size() || s->step.size() != k ||
      s->quantized.size() != k || s->continuous.size() != k)
    throw std::invalid_argument("inconsistent sensor settings");
  return s;
}

using Array = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

/// A Simulation with the Python objects it writes into kept alive.
struct PySimulation {
  std::shared_ptr<Robot> plant_robot, nominal_robot;
  Simulation sim;
  std::vector<Array> keep;  // the window's arrays, kept alive while the core writes into them
  std::vector<Array> keep_qp;  // the torque QP's (set_qp_window)
};

std::unique_ptr<PySimulation> make_simulation(std::shared_ptr<Robot> plant, std::shared_ptr<Robot> nominal,
                                              Reduction r, const ControllerSettings &controller,
                                              const std::vector<DisturbancePart> &disturbance, const Sensors *sensors,
                                              const Actuators *actuators, const Friction *friction,
                                              const Timing &timing, const Vec &q0, const Vec &eta0) {
  auto py = std::make_unique<PySimulation>();
  py->plant_robot = plant, py->nominal_robot = nominal;
  Simulation &s = py->sim;
  if (r.S.rows() != plant->nv() || r.S.rows() != nominal->nv() || q0.size() != plant->nq() ||
      eta0.size() != r.k() || r.q_index.size() != r.k() || r.continuous.size() != r.k())
    throw std::invalid_argument("the state and the reduction do not fit the models");
  s.plant.robot = plant.get();
  s.plant.reduction = r;
  setup_controller(s.controller, *nominal, controller, r);
  s.disturbance.parts = disturbance;
  if (sensors) s.sensors = make_sensors(*sensors, r.k());
  if (actuators) {
    s.actuators = std::make_unique<Actuators>(*actuators);
    s.actuators->lagged = Vec::Zero(r.k());
  }
  if (friction) s.friction = std::make_unique<Friction>(*friction);
  s.timing = timing;
  s.start(q0, eta0);
  return py;
}

/// The next window of samples [first, first + rows): the arrays it is
/// recorded into (at least `rows` rows each) and, with sensors, the noise of
/// its readings (one row per sample after the first of the run).
void set_window(PySimulation &py, const std::vector<Array> &buffers, long first, long rows, nb::object noise) {
  Simulation &s = py.sim;
  if (first != s.samples || rows < 1 || first + rows > s.timing.n_samples)
    throw std::invalid_argument("the window does not start at the next sample or runs past the end");
  constexpr std::size_t n_series = sizeof(kSeries) / sizeof(kSeries[0]);
  if (buffers.size() != n_series) throw std::invalid_argument("set_window takes one array per series of SERIES");
  const long nq = s.plant.robot->nq(), k = s.plant.reduction.k();
  const long p = s.policy ? s.policy->outputs : s.controller.outputs.p(), measured = s.sensors ? 1 : 0;
  // floats per row of each series, in kSeries order (-1: t, one-dimensional)
  const long widths[n_series] = {-1, nq, k, k, k, k, p, p, 3, 3, k, k, measured * nq, measured * k};
  double *data[n_series];
  for (std::size_t i = 0; i < n_series; ++i) {
    const Array &array = buffers[i];
    const bool fits = widths[i] < 0 ? array.ndim() == 1
                                     : array.ndim() == 2 && static_cast<long>(array.shape(1)) == widths[i];
    if (!fits || static_cast<long>(array.shape(0)) < rows)
      throw std::invalid_argument(std::string("the window's array '") + kSeries[i] +
                                  "' does not have the series' width or the window's rows");
    data[i] = array.data();
  }
  Recording rec;
  double **fields[n_series] = {&rec.t, &rec.q, &rec.eta, &rec.tau, &rec.d, &rec.d_hat, &rec.y, &rec.y_des,
                               &rec.ee, &rec.ee_des, &rec.tau_commanded, &rec.friction, &rec.q_measured,
                               &rec.eta_measured};
  for (std::size_t i = 0; i < n_series; ++i) *fields[i] = data[i];
  rec.first = first, rec.rows = rows;
  if (s.sensors) {
    using Table = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Table table = noise.is_none() ? Table() : nb::cast<Table>(noise);
    const long readings = rows - (first == 0 ? 1 : 0);
    if (table.size() && table.rows() != readings)
      throw std::invalid_argument("the noise table does not have one row per reading of the window");
    s.sensors->noise = std::move(table);
    s.sensors->reading = 0;
  }
  s.recording = rec;  // no QP series until set_qp_window gives this window's
  py.keep = buffers;
}

/// The torque QP's series of the window set last (qp_active (k,), qp_deficit
/// (2,) per row): called after set_window, for a controller with a QP.
void set_qp_window(PySimulation &py, const Array &active, const Array &deficit) {
  Simulation &s = py.sim;
  if (!s.controller.qp || s.policy) throw std::invalid_argument("the run's controller has no torque QP");
  const long k = s.plant.reduction.k(), rows = s.recording.rows;
  if (active.ndim() != 2 || static_cast<long>(active.shape(1)) != k || static_cast<long>(active.shape(0)) < rows ||
      deficit.ndim() != 2 || deficit.shape(1) != 2 || static_cast<long>(deficit.shape(0)) < rows)
    throw std::invalid_argument("the QP's window arrays do not have the series' widths or the window's rows");
  s.recording.qp_active = active.data();
  s.recording.qp_deficit = deficit.data();
  py.keep_qp = {active, deficit};
}

/// A Python policy called back by the core once per control sample, with
/// the GIL held (advance is called from Python): policy(t, q, eta) with
/// copies of the state or the sensors' readings, returning torques (k,) or
/// a ControlStep. A float array of k torques is read directly; anything
/// else goes through `torque` (mobman_pin/compiled/loop.py), which converts it
/// as the Python loop does or raises its error. An exception raised by the
/// policy (KeyboardInterrupt included) leaves the sample unstored and
/// propagates out of advance.
struct PyPolicy : ExternalPolicy {
  PySimulation *owner = nullptr;
  nb::object call, observe, step_type, torque, allocate;
  int k = 0;

  static Vec vector(nb::handle h) { return nb::cast<Vec>(h); }

  /// A new numpy array holding `values`: written into a numpy array made
  /// once, then copied by numpy (faster than exporting a fresh array).
  struct Fresh {
    nb::object copy;  // the bound method copy() of the array written into
    double *data = nullptr;
    nb::object operator()(const Vec &values) {
      if (!data) {
        nb::object array = nb::cast(values, nb::rv_policy::copy);
        data = nb::cast<Array>(array, false).data();
        copy = array.attr("copy");
      }
      std::copy(values.data(), values.data() + values.size(), data);
      return copy();
    }
  };
  Fresh fresh_q, fresh_eta, fresh_tau;

  void compute(double t, const Vec &q, const Vec &eta, ControlStep &step) override {
    nb::object out = call(t, fresh_q(q), fresh_eta(eta));
    const bool is_step = nb::isinstance(out, step_type);
    nb::object tau = is_step ? nb::object(out.attr("tau")) : out;
    using Torque = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;
    Torque array;
    if (!(nb::try_cast(tau, array, false) && static_cast<int>(array.shape(0)) == k))
      array = nb::cast<Torque>(torque(tau, t, is_step), false);
    step.tau.resize(k);
    auto view = array.view();
    for (int j = 0; j < k; ++j) step.tau[j] = view(j);
    has_y = has_y_des = has_d_hat = false, ee_des_size = 0;
    if (!is_step) return;
    nb::object y = out.attr("y"), y_des = out.attr("y_des"), ee_des = out.attr("ee_des"), d_hat = out.attr("d_hat");
    if (!d_hat.is_none()) {
      step.d_hat = vector(d_hat), has_d_hat = true;
      if (step.d_hat.size() != k) throw std::invalid_argument("the policy's d_hat does not have one entry per joint");
    }
    if (!ee_des.is_none()) {
      const Vec e = vector(ee_des);
      if (e.size() > 3) throw std::invalid_argument("the policy's ee_des has more than 3 entries");
      ee_des_size = static_cast<int>(e.size());
      for (int j = 0; j < ee_des_size; ++j) step.ee_des[j] = e[j];
    }
    if (!y.is_none()) {
      step.y = vector(y), has_y = true;
      if (!outputs) {  // the first outputs of the run: the recorder allocates their series
        nb::tuple arrays = nb::cast<nb::tuple>(allocate(step.y.size()));
        Array y_array = nb::cast<Array>(arrays[0], false), y_des_array = nb::cast<Array>(arrays[1], false);
        owner->sim.recording.y = y_array.data(), owner->sim.recording.y_des = y_des_array.data();
        owner->keep.push_back(y_array), owner->keep.push_back(y_des_array);
        outputs = step.y.size();
      }
      if (step.y.size() != outputs) throw std::invalid_argument("the policy's y changed its width during the run");
      if (!y_des.is_none()) {
        step.y_des = vector(y_des), has_y_des = true;
        if (step.y_des.size() != outputs) throw std::invalid_argument("the policy's y_des does not match its y");
      }
    }
  }

  void applied(const Vec &tau) override {
    if (!observe.is_none()) observe(fresh_tau(tau));
  }
};

/// Run the Python `policy` instead of the compiled controller (before the first window).
void use_policy(PySimulation &py, nb::object policy, nb::object observe, nb::object step_type, nb::object torque,
                nb::object allocate) {
  if (py.sim.samples) throw std::invalid_argument("the policy is set before the run starts");
  auto p = std::make_unique<PyPolicy>();
  p->owner = &py, p->k = py.sim.plant.reduction.k();
  p->call = policy, p->observe = observe, p->step_type = step_type, p->torque = torque, p->allocate = allocate;
  py.sim.policy = std::move(p);
}

/// One-dimensional float arrays a Python loop passes in (converted if need be).
using Input = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

/// The decoupling controller on its own: a policy a Python loop calls once
/// per control sample (mobman_pin/sim/compiled_policy.py). It writes every
/// step into the numpy arrays set_outputs gave (no allocation per call) and
/// returns cond(Phi_r) when Phi_r is singular (nothing is written then).
struct PyController {
  std::shared_ptr<Robot> nominal;
  Controller controller;
  ControlStep step;
  Vec q, eta, applied;  // the inputs, copied into storage of the right size
  // tau, y, y_des, d_hat, ee_des and the observer's first stage and last
  // sample's term: written after every step
  std::vector<Array> keep;
  int k = 0, p = 0;

  static void check_input(const Input &a, long size, const char *name) {
    if (static_cast<long>(a.shape(0)) != size)
      throw std::invalid_argument(std::string(name) + " has " + std::to_string(a.shape(0)) + " entries, not " +
                                  std::to_string(size));
  }

  double compute(double t, const Input &q_in, const Input &eta_in) {
    if (keep.empty()) throw std::invalid_argument("set_outputs is called before the first compute");
    check_input(q_in, q.size(), "q"), check_input(eta_in, k, "eta");
    std::copy(q_in.data(), q_in.data() + q.size(), q.data());
    std::copy(eta_in.data(), eta_in.data() + k, eta.data());
    controller.compute(t, q, eta, step);
    if (step.condition > 0.0) return step.condition;
    std::copy(step.tau.data(), step.tau.data() + k, keep[0].data());
    std::copy(step.y.data(), step.y.data() + p, keep[1].data());
    std::copy(step.y_des.data(), step.y_des.data() + p, keep[2].data());
    std::copy(step.ee_des.data(), step.ee_des.data() + 3, keep[4].data());
    if (const Observer *o = controller.observer.get()) {  // d_hat is its estimate
      const Vec &previous = o->momentum ? o->previous_momentum_term : o->previous_eta;
      std::copy(o->estimate.data(), o->estimate.data() + k, keep[3].data());
      std::copy(o->first_stage.data(), o->first_stage.data() + k, keep[5].data());
      std::copy(previous.data(), previous.data() + k, keep[6].data());
    }
    if (controller.qp) {  // set_outputs took the QP's two arrays as well
      std::copy(step.qp_active.data(), step.qp_active.data() + k, keep[7].data());
      std::copy(step.qp_deficit.data(), step.qp_deficit.data() + 2, keep[8].data());
    }
    return 0.0;
  }

  void observe(const Input &tau) {
    check_input(tau, k, "tau");
    std::copy(tau.data(), tau.data() + k, applied.data());
    controller.applied(applied);
  }
};

std::unique_ptr<PyController> make_controller(std::shared_ptr<Robot> nominal, const Reduction &r,
                                              const ControllerSettings &settings) {
  const long k = r.k(), n_arm = k - 2, p = settings.outputs.p();
  auto fits = [](long size, long expected, const char *what) {
    if (size != expected)
      throw std::invalid_argument(std::string("the controller's ") + what + " has " + std::to_string(size) +
                                  " entries, not " + std::to_string(expected));
  };
  if (r.S.rows() != nominal->nv() || k < 3) throw std::invalid_argument("the reduction does not fit the nominal model");
  fits(r.q_index.size(), k, "reduction.q_index");
  fits(r.continuous.size(), k, "reduction.continuous");
  fits(r.q_neutral.size(), nominal->nq(), "reduction.q_neutral");
  const Outputs &o = settings.outputs;
  fits(o.arm_columns.size(), n_arm, "outputs.arm_columns");
  fits(o.o_star.size(), o.position_rows, "outputs.o_star");
  fits(o.p2, o.position_rows + (o.pose ? 3 : 0), "outputs.p2 (position rows and orientation rows)");
  fits(settings.kp.size(), p, "kp"), fits(settings.kd.size(), p, "kd");
  const Redundancy &red = settings.redundancy;
  fits(red.posture.size(), n_arm, "redundancy.posture");
  fits(red.limit_low.size(), n_arm, "redundancy.limit_low");
  fits(red.limit_high.size(), n_arm, "redundancy.limit_high");
  if (settings.law) {
    const std::string why = misfit(*settings.law, p, k);
    if (!why.empty()) throw std::invalid_argument("the controller's " + why);
  }
  if (settings.observer) {
    fits(settings.observer->blend.size(), k, "observer.blend");
    if (settings.observer->order != 1 && settings.observer->order != 2)
      throw std::invalid_argument("the controller's observer.order is " + std::to_string(settings.observer->order) +
                                  ", not 1 or 2");
  }
  auto py = std::make_unique<PyController>();
  py->nominal = nominal;
  setup_controller(py->controller, *nominal, settings, r);
  py->controller.reduction.prepare();
  py->controller.start();
  py->k = static_cast<int>(k), py->p = static_cast<int>(p);
  py->q = Vec::Zero(nominal->nq()), py->eta = Vec::Zero(k), py->applied = Vec::Zero(k);
  return py;
}

/// The arrays every step is written into: tau (k,), y (p,), y_des (p,),
/// d_hat (k,), ee_des (3,), and the observer's first stage (k,) and last
/// sample's term (k,), float64 and C-contiguous (not copied).
void set_outputs(PyController &c, const std::vector<Array> &arrays) {
  const std::size_t n = c.controller.qp ? 9 : 7;
  const char *names[9] = {"tau", "y", "y_des", "d_hat", "ee_des", "first_stage", "previous", "qp_active", "qp_deficit"};
  const long widths[9] = {c.k, c.p, c.p, c.k, 3, c.k, c.k, c.k, 2};
  if (arrays.size() != n)
    throw std::invalid_argument(c.controller.qp ? "set_outputs takes nine arrays: tau, y, y_des, d_hat, ee_des, "
                                                  "first_stage, previous, qp_active, qp_deficit"
                                                : "set_outputs takes seven arrays: tau, y, y_des, d_hat, ee_des, "
                                                  "first_stage, previous");
  for (std::size_t i = 0; i < n; ++i)
    if (arrays[i].ndim() != 1 || static_cast<long>(arrays[i].shape(0)) != widths[i])
      throw std::invalid_argument(std::string("the output array '") + names[i] + "' is not one-dimensional with " +
                                  std::to_string(widths[i]) + " entries");
  c.keep = arrays;
}

/// (estimate, first stage, the last sample's term, whether there is one): the observer's state.
std::tuple<Vec, Vec, Vec, bool> observer_state(const Controller &c) {
  const Observer *o = c.observer.get();
  if (!o) throw std::invalid_argument("the controller has no observer");
  const Vec &previous = o->momentum ? o->previous_momentum_term : o->previous_eta;
  return std::make_tuple(o->estimate, o->first_stage, previous, o->has_previous);
}

/// Take a Python controller's state (DecouplingController.state, DisturbanceObserver.state).
void set_state(PyController &py, const Vec &tau_previous, long damped_samples, nb::object observer) {
  Controller &c = py.controller;
  if (tau_previous.size() != py.k) throw std::invalid_argument("tau_previous does not have one entry per joint");
  c.tau_previous = tau_previous, c.damped_samples = damped_samples;
  if (observer.is_none() != !c.observer)
    throw std::invalid_argument("the state's observer does not match the controller's");
  if (observer.is_none()) return;
  auto [estimate, first_stage, previous] = nb::cast<std::tuple<Vec, Vec, std::optional<Vec>>>(observer);
  Observer &o = *c.observer;
  if (estimate.size() != py.k || first_stage.size() != py.k || (previous && previous->size() != py.k))
    throw std::invalid_argument("the observer's state does not have one entry per joint");
  o.estimate = estimate, o.first_stage = first_stage, o.has_previous = previous.has_value();
  if (previous) (o.momentum ? o.previous_momentum_term : o.previous_eta) = *previous;
}

/// Mean wall time [us] of `call` over `repeats` calls, after one call to warm it up.
template <class Call>
double mean_time_us(int repeats, Call &&call) {
  using clock = std::chrono::steady_clock;
  call();
  const auto start = clock::now();
  for (int i = 0; i < repeats; ++i) call();
  return std::chrono::duration<double, std::micro>(clock::now() - start).count() / repeats;
}

/// Mean wall time [us] of each call of the Robot interface over `repeats` calls.
nb::dict time_calls(const Robot &r, const Vec &q, const Vec &v, int repeats) {
  auto data = r.make_data();
  Vec drift, out;
  EndEffectorMotion motion;
  volatile double sink = 0.0;
  auto time = [&](auto &&call) { return mean_time_us(repeats, call); };
  nb::dict result;
  result["mass_and_bias"] = time([&] {  // as the loop calls it: M's upper triangle and b, not copied
    const Robot::MassAndBias passes = r.mass_and_bias(*data, q, v);
    sink = sink + passes.upper(0, 0) + passes.bias[0];
  });
  result["end_effector_motion_and_drift"] = time([&] {
    r.end_effector_motion(*data, q, v, motion, &drift);
    sink = sink + drift[0];
  });
  result["end_effector_motion"] = time([&] { r.end_effector_motion(*data, q, v, motion); sink = sink + motion.position[0]; });
  result["end_effector_position"] = time([&] { sink = sink + r.end_effector_position(*data, q)[0]; });
  result["integrate"] = time([&] { r.integrate(q, v, out); sink = sink + out[0]; });
  return result;
}

/// Mean wall time [us] of the reduced forward dynamics, its derivatives, one
/// Euler step with Fx, Fu, Pinocchio's computeRNEADerivatives alone at
/// (q, S eta, S etadot) and the compiled plant's derivative (Plant::derivative,
/// the loop's forward dynamics) over `repeats` calls each, in C++ (benchmarks/derivatives.py).
nb::dict time_derivatives(const Robot &r, const VecRef &q, const VecRef &eta, const VecRef &torque, const MatRef &S,
                          double dt, int repeats) {
  auto data = r.make_data();
  Vec etadot;
  ReducedDerivatives f;
  EulerStepDerivatives step;
  volatile double sink = 0.0;
  auto time = [&](auto &&call) { return mean_time_us(repeats, call); };
  nb::dict result;
  r.forward_dynamics_derivatives(*data, q, eta, torque, S, f);
  const Vec v = S * eta, a = S * f.etadot;
  result["rnea_derivatives"] = time([&] { r.rnea_derivatives(*data, q, v, a); });
  Plant plant;  // the compiled plant's own forward dynamics (simulation.cpp), for its cost
  plant.robot = &r;
  plant.reduction.S = S;
  plant.reduction.prepare();
  plant.data = r.make_data();
  const Vec q_ = q, eta_ = eta, torque_ = torque;
  Vec state;
  result["plant_derivative"] = time([&] {
    plant.derivative(q_, eta_, torque_, state);
    sink = sink + state[0];
  });
  result["forward_dynamics"] = time([&] {
    r.forward_dynamics(*data, q, eta, torque, S, etadot);
    sink = sink + etadot[0];
  });
  result["forward_dynamics_derivatives"] = time([&] {
    r.forward_dynamics_derivatives(*data, q, eta, torque, S, f);
    sink = sink + f.dq(0, 0);
  });
  result["euler_step_derivatives"] = time([&] {
    r.euler_step_derivatives(*data, q, eta, torque, dt, S, step);
    sink = sink + step.Fx(0, 0);
  });
  return result;
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "mobman_pin's compiled closed loop (see mobman_pin/compiled/bridge.py)";
  nb::class_<JointSpec>(m, "JointSpec")
    .def(nb::init<>())
    .def_rw("type", &JointSpec::type)
    .def_rw("parent", &JointSpec::parent)
    .def_rw("placement", &JointSpec::placement)
    .def_rw("axis", &JointSpec::axis)
    .def_rw("mass", &JointSpec::mass)
    .def_rw("lever", &JointSpec::lever)
    .def_rw("inertia", &JointSpec::inertia);

  nb::class_<Robot>(m, "Robot")
    .def(nb::init<const std::vector<JointSpec> &, int, const Eigen::Matrix4d &, const Vec3 &, const Vec &>(),
         "joints"_a, "end_effector_parent"_a, "end_effector_placement"_a, "gravity"_a, "armature"_a)
    .def_prop_ro("nq", &Robot::nq)
    .def_prop_ro("nv", &Robot::nv)
    .def("joint_layout", &Robot::joint_layout)
    .def("mass_and_bias",
         [](const Robot &r, const Vec &q, const Vec &v) {
           auto data = r.make_data();
           Mat M;
           Vec b;
           r.mass_and_bias(*data, q, v, M, b);
           return std::make_pair(M, b);
         })
    .def("momentum_drift",
         [](const Robot &r, const Vec &q, const Vec &v) {
           auto data = r.make_data();
           EndEffectorMotion motion;
           Vec drift;
           r.end_effector_motion(*data, q, v, motion, &drift);
           return drift;
         },
         "q"_a, "v"_a, "C(q, v)^T v - g(q) (nv,), as the observer gets it")
    .def("end_effector_position", [](const Robot &r, const Vec &q) {
      auto data = r.make_data();
      return r.end_effector_position(*data, q);
    })
    .def("ground_wrenches", &Robot::ground_wrenches, "Q"_a, "Eta"_a, "Torque"_a, "S"_a,
         "Per sample: the root joint's spatial force (linear, angular) and the generalized force's base rows, "
         "(N, 9), at the rolling plant's acceleration (mobman_pin/sim/ground.py)")
    .def("forward_dynamics",
         [](const Robot &r, const VecRef &q, const VecRef &eta, const VecRef &torque, const MatRef &S) {
           Vec etadot;
           r.forward_dynamics(r.own_data(), q, eta, torque, S, etadot);
           return etadot;
         },
         "q"_a, "eta"_a, "torque"_a, "S"_a,
         "etadot = M~^-1 (torque - S^T b) (k,), eq. 5, torque = tau + d in eta order "
         "(MobileManipulator.state_derivative's etadot)")
    .def("forward_dynamics_derivatives",
         [](const Robot &r, const VecRef &q, const VecRef &eta, const VecRef &torque, const MatRef &S) {
           ReducedDerivatives f;
           r.forward_dynamics_derivatives(r.own_data(), q, eta, torque, S, f);
           return nb::make_tuple(std::move(f.etadot), std::move(f.dq), std::move(f.deta), std::move(f.dtau));
         },
         "q"_a, "eta"_a, "torque"_a, "S"_a,
         "(etadot, detadot_dq, detadot_deta, detadot_dtau) at (q, eta) under torque = tau + d: "
         "mobman_pin/model/derivatives.py's forward_dynamics_derivatives")
    .def("euler_step_derivatives",
         [](const Robot &r, const VecRef &q, const VecRef &eta, const VecRef &torque, double dt, const MatRef &S) {
           EulerStepDerivatives step;
           r.euler_step_derivatives(r.own_data(), q, eta, torque, dt, S, step);
           ReducedDerivatives &f = step.dynamics;
           return nb::make_tuple(std::move(step.q), std::move(step.eta), std::move(step.Fx), std::move(step.Fu),
                                 std::move(f.etadot), std::move(f.dq), std::move(f.deta), std::move(f.dtau));
         },
         "q"_a, "eta"_a, "torque"_a, "dt"_a, "S"_a,
         "(q+, eta+, Fx, Fu, etadot, detadot_dq, detadot_deta, detadot_dtau) of one symplectic Euler step: "
         "mobman_pin/model/derivatives.py's euler_step_derivatives")
    .def("time_derivatives", &time_derivatives, "q"_a, "eta"_a, "torque"_a, "S"_a, "dt"_a, "repeats"_a,
         "Mean time [us] of forward_dynamics, forward_dynamics_derivatives, euler_step_derivatives, "
         "computeRNEADerivatives alone (rnea_derivatives) and the compiled plant's forward dynamics "
         "(plant_derivative), timed in C++ (benchmarks/derivatives.py).")
    .def("time_calls", &time_calls, "q"_a, "v"_a, "repeats"_a,
         "Median-free mean time [us] of each Pinocchio call the loop makes, timed in C++ (benchmarks/core.py).");

  auto reduction = nb::class_<Reduction>(m, "Reduction")
    .def(nb::init<>())
    .def_rw("S", &Reduction::S)
    .def_rw("q_index", &Reduction::q_index)
    .def_rw("q_neutral", &Reduction::q_neutral);
  def_flags(reduction, "continuous", &Reduction::continuous);

  nb::enum_<PlanarReference::Kind>(m, "ReferenceKind")
    .value("circle", PlanarReference::kCircle)
    .value("figure_eight", PlanarReference::kFigureEight)
    .value("line", PlanarReference::kLine);
  auto reference = nb::class_<PlanarReference>(m, "PlanarReference")
    .def(nb::init<>())
    .def_rw("kind", &PlanarReference::kind)
    .def_rw("radius", &PlanarReference::radius)
    .def_rw("rate", &PlanarReference::rate)
    .def_rw("phase", &PlanarReference::phase)
    .def_rw("size", &PlanarReference::size);
  def_pair(reference, "center", &PlanarReference::center);
  def_pair(reference, "start", &PlanarReference::start);
  def_pair(reference, "velocity", &PlanarReference::velocity);

  nb::class_<ArmReference>(m, "ArmReference")
    .def(nb::init<>())
    .def_rw("hold", &ArmReference::hold)
    .def_rw("radius", &ArmReference::radius)
    .def_rw("rate", &ArmReference::rate)
    .def_rw("phase", &ArmReference::phase)
    .def_rw("first", &ArmReference::first)
    .def_rw("second", &ArmReference::second);

  nb::enum_<DisturbancePart::Kind>(m, "DisturbanceKind")
    .value("sines", DisturbancePart::kSines)
    .value("pulses", DisturbancePart::kPulses);
  nb::class_<DisturbancePart>(m, "DisturbancePart")
    .def(nb::init<>())
    .def_rw("kind", &DisturbancePart::kind)
    .def_rw("amplitudes", &DisturbancePart::amplitudes)
    .def_rw("frequencies", &DisturbancePart::frequencies)
    .def_rw("phases", &DisturbancePart::phases)
    .def_rw("instants", &DisturbancePart::instants)
    .def_rw("amplitude", &DisturbancePart::amplitude)
    .def_rw("duration", &DisturbancePart::duration)
    .def_rw("half_sine", &DisturbancePart::half_sine);

  nb::class_<Outputs>(m, "Outputs")
    .def(nb::init<>())
    .def_rw("pose", &Outputs::pose)
    .def_rw("p2", &Outputs::p2)
    .def_rw("position_rows", &Outputs::position_rows)
    .def_rw("o_star", &Outputs::o_star)
    .def_rw("o_star_z", &Outputs::o_star_z)
    .def_rw("rotation_star_t", &Outputs::rotation_star_t)
    .def_rw("point_jacobian_body", &Outputs::point_jacobian_body)
    .def_rw("max_condition", &Outputs::max_condition)
    .def_rw("arm_columns", &Outputs::arm_columns);

  nb::class_<Redundancy>(m, "Redundancy")
    .def(nb::init<>())
    .def_rw("posture_kp", &Redundancy::posture_kp)
    .def_rw("posture_kd", &Redundancy::posture_kd)
    .def_rw("limit_gain", &Redundancy::limit_gain)
    .def_rw("damping", &Redundancy::damping)
    .def_rw("singular_condition", &Redundancy::singular_condition)
    .def_rw("posture", &Redundancy::posture)
    .def_rw("limit_low", &Redundancy::limit_low)
    .def_rw("limit_high", &Redundancy::limit_high);

  nb::class_<Observer>(m, "Observer")
    .def(nb::init<>())
    .def_rw("momentum", &Observer::momentum)
    .def_rw("order", &Observer::order)
    .def_rw("blend", &Observer::blend)
    .def_rw("inv_dt", &Observer::inv_dt);

  // one class per law, named as its Python reference (ControllerSettings.law holds one of them)
  nb::class_<PIDLaw>(m, "PIDLaw")
    .def(nb::init<>())
    .def_rw("kp", &PIDLaw::kp)
    .def_rw("kd", &PIDLaw::kd)
    .def_rw("ki", &PIDLaw::ki)
    .def_rw("integral_limit", &PIDLaw::integral_limit)
    .def_rw("dt", &PIDLaw::dt);
  nb::class_<SlidingModeLaw>(m, "SlidingModeLaw")
    .def(nb::init<>())
    .def_rw("slope", &SlidingModeLaw::slope)
    .def_rw("gain", &SlidingModeLaw::gain)
    .def_rw("layer", &SlidingModeLaw::layer);
  nb::class_<SuperTwistingLaw>(m, "SuperTwistingLaw")
    .def(nb::init<>())
    .def_rw("slope", &SuperTwistingLaw::slope)
    .def_rw("k1", &SuperTwistingLaw::k1)
    .def_rw("k2", &SuperTwistingLaw::k2)
    .def_rw("dt", &SuperTwistingLaw::dt);
  nb::class_<TimeDelayLaw>(m, "TimeDelayLaw")
    .def(nb::init<>())
    .def_rw("kp", &TimeDelayLaw::kp)
    .def_rw("kd", &TimeDelayLaw::kd)
    .def_rw("m_bar", &TimeDelayLaw::m_bar)
    .def_rw("m_bar_scale", &TimeDelayLaw::m_bar_scale)
    .def_rw("dt", &TimeDelayLaw::dt);
  nb::class_<ADRCLaw>(m, "ADRCLaw")
    .def(nb::init<>())
    .def_rw("omega_c", &ADRCLaw::omega_c)
    .def_rw("eso_transition", &ADRCLaw::eso_transition)
    .def_rw("eso_input", &ADRCLaw::eso_input)
    .def_rw("eso_gain", &ADRCLaw::eso_gain)
    .def_rw("dt", &ADRCLaw::dt);

  nb::class_<ControllerSettings>(m, "ControllerSettings")
    .def(nb::init<>())
    .def_rw("outputs", &ControllerSettings::outputs)
    .def_rw("reference", &ControllerSettings::reference)
    .def_rw("arm_reference", &ControllerSettings::arm_reference)
    .def_rw("kp", &ControllerSettings::kp)
    .def_rw("kd", &ControllerSettings::kd)
    .def_rw("redundancy", &ControllerSettings::redundancy)
    .def_rw("observe_applied", &ControllerSettings::observe_applied)
    .def_rw("observer", &ControllerSettings::observer)
    .def_rw("qp", &ControllerSettings::qp)
    .def_rw("law", &ControllerSettings::law);

  auto sensors = nb::class_<Sensors>(m, "Sensors")
    .def(nb::init<>())
    .def_rw("step", &Sensors::step)
    .def_rw("divisor", &Sensors::divisor)
    .def_rw("position_noise", &Sensors::position_noise)
    .def_rw("velocity_noise", &Sensors::velocity_noise)
    .def_rw("external", &Sensors::external)
    .def_rw("pose_noise", &Sensors::pose_noise)
    .def_rw("filter_blend", &Sensors::filter_blend)
    .def_rw("dt", &Sensors::dt)
    .def_rw("small_rotation", &Sensors::small_rotation)
    .def_rw("twist", &Sensors::twist)
    .def_rw("wrapped", &Sensors::wrapped)
    .def_rw("angles_true", &Sensors::angles_true)
    .def_rw("angles", &Sensors::angles)
    .def_rw("rates", &Sensors::rates)
    .def_rw("pose", &Sensors::pose)
    .def_rw("line_q", &Sensors::line_q)
    .def_rw("line_eta", &Sensors::line_eta);
  def_flags(sensors, "quantized", &Sensors::quantized);
  def_flags(sensors, "continuous", &Sensors::continuous);

  nb::class_<Actuators>(m, "Actuators")
    .def(nb::init<>())
    .def_rw("limits", &Actuators::limits)
    .def_rw("blend", &Actuators::blend);

  nb::class_<Friction>(m, "Friction")
    .def(nb::init<>())
    .def_rw("viscous", &Friction::viscous)
    .def_rw("coulomb", &Friction::coulomb)
    .def_rw("smoothing_speed", &Friction::smoothing_speed);

  nb::class_<Timing>(m, "Timing")
    .def(nb::init<>())
    .def_rw("dt_control", &Timing::dt_control)
    .def_rw("dt_plant", &Timing::dt_plant)
    .def_rw("substeps", &Timing::substeps)
    .def_rw("n_samples", &Timing::n_samples)
    .def_rw("blow_up_speed", &Timing::blow_up_speed)
    .def_rw("series_switch", &Timing::series_switch);

  nb::class_<PySimulation>(m, "Simulation")
    .def(nb::new_(&make_simulation), "plant"_a, "nominal"_a, "reduction"_a, "controller"_a, "disturbance"_a,
         "sensors"_a.none(), "actuators"_a.none(), "friction"_a.none(), "timing"_a, "q0"_a, "eta0"_a)
    .def("set_window", &set_window, "buffers"_a.noconvert(), "first"_a, "rows"_a, "noise"_a.none(),
         "Record the samples [first, first + rows) into buffers (advance returns when they are done).")
    .def("set_qp_window", &set_qp_window, "active"_a.noconvert(), "deficit"_a.noconvert(),
         "Record the torque QP's active bounds (k,) and deficits (2,) of the window set last.")
    .def_prop_ro("unsolved_samples", [](const PySimulation &p) { return p.sim.controller.unsolved_samples; })
    .def("use_policy", &use_policy, "policy"_a, "observe"_a.none(), "step_type"_a, "torque"_a, "allocate"_a,
         "Call the Python policy back once per control sample instead of the compiled controller.")
    .def("release_policy", [](PySimulation &p) { p.sim.policy.reset(); },
         "Drop the references to the Python policy (the run has ended): the garbage collector cannot see them.")
    .def("advance", [](PySimulation &p, double budget) { return static_cast<int>(p.sim.advance(budget)); },
         "budget"_a)
    .def_prop_ro("samples", [](const PySimulation &p) { return p.sim.samples; })
    .def_prop_ro("q", [](const PySimulation &p) { return p.sim.q; })
    .def_prop_ro("eta", [](const PySimulation &p) { return p.sim.eta; })
    .def_prop_ro("bad_tau", [](const PySimulation &p) { return p.sim.bad_tau; })
    .def_prop_ro("condition", [](const PySimulation &p) { return p.sim.condition; })
    .def_prop_ro("failed_q", [](const PySimulation &p) { return p.sim.failed_q; })
    .def_prop_ro("failed_at", [](const PySimulation &p) { return p.sim.failed_at; })
    .def_prop_ro("damped_samples", [](const PySimulation &p) { return p.sim.controller.damped_samples; })
    .def_prop_ro("tau_previous", [](const PySimulation &p) { return p.sim.controller.tau_previous; },
                 "The torque [N m] the controller's observer takes as held over the last period.")
    .def_prop_ro("observer_state", [](const PySimulation &p) { return observer_state(p.sim.controller); },
                 "(estimate, first stage, the last sample's term, whether there is one): the observer's state.")
    .def_prop_ro("law_state", [](const PySimulation &p) { return law_state(p.sim.controller); },
                 "The control law's memory (empty for the PD outer loop or a law without one).");

  nb::class_<PyController>(m, "ControllerPolicy")
    .def(nb::new_(&make_controller), "nominal"_a, "reduction"_a, "controller"_a,
         "The decoupling controller on the nominal model, from the settings a whole loop takes.")
    .def("set_outputs", &set_outputs, "arrays"_a.noconvert(),
         "The arrays every step is written into: tau (k,), y (p,), y_des (p,), d_hat (k,), ee_des (3,), "
         "the observer's first stage (k,) and last sample's term (k,).")
    .def("compute", &PyController::compute, "t"_a, "q"_a, "eta"_a,
         "One control step at t [s] from (q, eta): 0, or cond(Phi_r) when Phi_r is singular (nothing written).")
    .def("observe_applied", &PyController::observe, "tau"_a,
         "The torque [N m] that reaches the plant over the coming period (kept when the observer uses it).")
    .def("reset", [](PyController &c) { c.controller.reset(); },
         "Restart: no torque held, no damped sample, the observer's past forgotten.")
    .def("set_state", &set_state, "tau_previous"_a, "damped_samples"_a, "observer"_a.none(),
         "Take a Python controller's state: (estimate, first stage, the last sample's term or None) of its observer.")
    .def_prop_ro("k", [](const PyController &c) { return c.k; })
    .def_prop_ro("p", [](const PyController &c) { return c.p; })
    .def_prop_ro("nq", [](const PyController &c) { return static_cast<int>(c.q.size()); })
    .def_prop_ro("has_observer", [](const PyController &c) { return static_cast<bool>(c.controller.observer); })
    .def_prop_ro("damped_samples", [](const PyController &c) { return c.controller.damped_samples; })
    .def_prop_ro("has_qp", [](const PyController &c) { return static_cast<bool>(c.controller.qp); })
    .def_prop_ro("unsolved_samples", [](const PyController &c) { return c.controller.unsolved_samples; })
    .def_prop_ro("tau_previous", [](const PyController &c) { return c.controller.tau_previous; },
                 "The torque [N m] the observer takes as held over the last period.")
    .def_prop_ro("observer_state", [](const PyController &c) { return observer_state(c.controller); },
                 "(estimate, first stage, the last sample's term, whether there is one): the observer's state.")
    .def_prop_ro("law_state", [](const PyController &c) { return law_state(c.controller); },
                 "The control law's memory (empty for the PD outer loop or a law without one).")
    .def("set_law_state", [](PyController &c, const Vec &memory) { set_law_state(c.controller, memory); },
         "memory"_a, "Take a Python law's memory (OuterLoop.state).");

  nb::class_<QPSettings>(m, "QPSettings")
    .def(nb::init<>())
    .def_rw("tau_min", &QPSettings::tau_min)
    .def_rw("tau_max", &QPSettings::tau_max)
    .def_rw("rate_step", &QPSettings::rate_step)
    .def_rw("weights", &QPSettings::weights)
    .def_rw("p", &QPSettings::p)
    .def_rw("redundant", &QPSettings::redundant)
    .def_rw("warm_start", &QPSettings::warm_start)
    .def_rw("tolerance", &QPSettings::tolerance)
    .def_rw("infeasibility", &QPSettings::infeasibility)
    .def_rw("max_iterations", &QPSettings::max_iterations)
    .def_rw("max_inner_iterations", &QPSettings::max_inner_iterations)
    .def_rw("retry_iterations", &QPSettings::retry_iterations)
    .def_rw("active_tolerance", &QPSettings::active_tolerance);

  nb::class_<TorqueQP>(m, "TorqueQP")
    .def(nb::init<const QPSettings &>(), "settings"_a,
         "The torque-limited QP's stages (mobman_pin/control/torque_qp.py), from its settings.")
    .def("reset", &TorqueQP::reset, "Forget the previous solutions: the next solve starts cold.")
    .def(
        "within",
        [](const TorqueQP &qp, const Vec &tau, const Vec &tau_previous) {
          if (tau.size() != qp.k() || tau_previous.size() != qp.k())
            throw std::invalid_argument("TorqueQP.within: tau, tau_previous (k,)");
          return qp.within(tau, tau_previous);
        },
        "tau"_a, "tau_previous"_a, "Whether tau (k,) lies within the sample's box.")
    .def(
        "solve",
        [](TorqueQP &qp, const Mat &M, const Vec &C, const Vec &d_hat, const Mat &Phi, const Vec &phidot_eta,
           const Vec &zeta, const Vec &posture, const Vec &tau_previous) {
          const int k = qp.k(), p = qp.settings().p;
          if (M.rows() != k || M.cols() != k || C.size() != k || d_hat.size() != k || Phi.rows() != p ||
              Phi.cols() != k || phidot_eta.size() != p || zeta.size() != p || tau_previous.size() != k ||
              (qp.settings().redundant && posture.size() != k))
            throw std::invalid_argument("TorqueQP.solve: M (k, k), C, d_hat (k,), Phi (p, k), phidot_eta, zeta (p,), "
                                        "posture (k,) for a redundant arm, tau_previous (k,)");
          QPSolution out;
          qp.solve(M, C, d_hat, Phi, phidot_eta, zeta, posture, tau_previous, out);
          return nb::make_tuple(out.tau, out.etadot, out.active, out.deficit, out.iterations, out.solved);
        },
        "M"_a, "C"_a, "d_hat"_a, "Phi"_a, "phidot_eta"_a, "zeta"_a, "posture"_a, "tau_previous"_a,
        "(tau, etadot, active, deficit, iterations, solved) of one sample.")
    .def(
        "time_solves",
        [](TorqueQP &qp, const std::vector<std::tuple<Mat, Vec, Vec, Mat, Vec, Vec, Vec, Vec>> &inputs) {
          // the inputs converted first, so the clock sees the solves alone (benchmarks/core.py)
          const int k = qp.k(), p = qp.settings().p;
          for (const auto &[M, C, d_hat, Phi, phidot_eta, zeta, posture, tau_previous] : inputs)
            if (M.rows() != k || M.cols() != k || C.size() != k || d_hat.size() != k || Phi.rows() != p ||
                Phi.cols() != k || phidot_eta.size() != p || zeta.size() != p || posture.size() != k ||
                tau_previous.size() != k)
              throw std::invalid_argument("TorqueQP.time_solves: tuples as solve's arguments, posture (k,)");
          QPSolution out;
          long iterations = 0;
          const auto start = std::chrono::steady_clock::now();
          for (const auto &[M, C, d_hat, Phi, phidot_eta, zeta, posture, tau_previous] : inputs) {
            qp.solve(M, C, d_hat, Phi, phidot_eta, zeta, posture, tau_previous, out);
            iterations += out.iterations;
          }
          const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
          return nb::make_tuple(elapsed.count(), iterations);
        },
        "inputs"_a,
        "(seconds, proxsuite's iterations) of solving each tuple of solve's arguments in turn, timed in C++.")
    .def_prop_ro("k", &TorqueQP::k);

  nb::list series;
  for (const char *name : kSeries) series.append(name);
  m.attr("SERIES") = nb::tuple(series);
  m.attr("SOURCE_DIGEST") = MOBMAN_SOURCE_DIGEST;
  m.attr("RUNNING") = static_cast<int>(Simulation::kRunning);
  m.attr("COMPLETED") = static_cast<int>(Simulation::kCompleted);
  m.attr("DIVERGED") = static_cast<int>(Simulation::kDiverged);
  m.attr("BAD_TORQUE") = static_cast<int>(Simulation::kBadTorque);
  m.attr("SINGULAR") = static_cast<int>(Simulation::kSingular);
}
