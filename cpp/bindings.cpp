// Python bindings of the compiled core (nanobind): mobman_pin._core.
//
// Python builds everything (mobman_pin/core.py) and passes plain numbers and
// arrays: the robot's joints, each component's settings as a dict, and,
// window by window, the arrays the run is recorded into and the sensors'
// noise. advance() runs for a slice of wall time (or until the window is
// full) and returns, so Ctrl-C and SIGTERM are handled by Python between slices.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/unique_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <chrono>
#include <memory>
#include <stdexcept>

#include "simulation.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace mobman;

namespace {

template<typename T> T get(const nb::dict &d, const char *key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("core settings lack '") + key + "'");
  try {
    return nb::cast<T>(d[key]);
  } catch (const std::exception &) {
    throw std::invalid_argument(std::string("core setting '") + key + "' has the wrong type");
  }
}

nb::dict table(const nb::dict &d, const char *key) { return get<nb::dict>(d, key); }

Eigen::Array<bool, Eigen::Dynamic, 1> flags(const nb::dict &d, const char *key) {
  return get<Eigen::VectorXi>(d, key).array() != 0;
}

Reduction make_reduction(const nb::dict &d) {
  Reduction r;
  r.S = get<Mat>(d, "S");
  r.q_index = get<Eigen::VectorXi>(d, "q_index");
  r.continuous = flags(d, "continuous");
  r.q_neutral = get<Vec>(d, "q_neutral");
  return r;
}

PlanarReference make_reference(const nb::dict &d) {
  PlanarReference r;
  const auto kind = get<std::string>(d, "kind");
  if (kind == "circle") {
    r.kind = PlanarReference::kCircle;
    r.radius = get<double>(d, "radius"), r.rate = get<double>(d, "rate"), r.phase = get<double>(d, "phase");
  } else if (kind == "figure_eight") {
    r.kind = PlanarReference::kFigureEight;
    r.size = get<double>(d, "size"), r.rate = get<double>(d, "rate");
  } else if (kind == "line") {
    r.kind = PlanarReference::kLine;
    const Vec start = get<Vec>(d, "start"), velocity = get<Vec>(d, "velocity");
    for (int i = 0; i < 2; ++i) r.start[i] = start[i], r.velocity[i] = velocity[i];
    return r;
  } else {
    throw std::invalid_argument("the compiled core has no reference " + kind);
  }
  const Vec center = get<Vec>(d, "center");
  r.center[0] = center[0], r.center[1] = center[1];
  return r;
}

ArmReference make_arm_reference(const nb::dict &d) {
  ArmReference r;
  r.hold = get<bool>(d, "hold");
  if (!r.hold) {
    r.radius = get<double>(d, "radius"), r.rate = get<double>(d, "rate"), r.phase = get<double>(d, "phase");
    r.first = get<int>(d, "first"), r.second = get<int>(d, "second");
  }
  return r;
}

Disturbance make_disturbance(const nb::list &parts) {
  Disturbance out;
  for (nb::handle h : parts) {
    const nb::dict d = nb::cast<nb::dict>(h);
    DisturbancePart part;
    const auto kind = get<std::string>(d, "kind");
    if (kind == "sines") {
      part.kind = DisturbancePart::kSines;
      part.amplitudes = get<std::vector<double>>(d, "amplitudes");
      part.frequencies = get<std::vector<double>>(d, "frequencies");
      part.phases = get<std::vector<double>>(d, "phases");
    } else if (kind == "pulses") {
      part.kind = DisturbancePart::kPulses;
      part.instants = get<std::vector<double>>(d, "instants");
      part.amplitude = get<double>(d, "amplitude");
      part.duration = get<double>(d, "duration");
      part.half_sine = get<bool>(d, "half_sine");
    } else {
      throw std::invalid_argument("the compiled core has no disturbance " + kind);
    }
    out.parts.push_back(part);
  }
  return out;
}

void setup_controller(Controller &c, const Robot &nominal, const nb::dict &d, const Reduction &reduction) {
  c.robot = &nominal;
  c.reduction = reduction;
  const nb::dict o = table(d, "outputs");
  c.outputs.pose = get<bool>(o, "pose");
  c.outputs.p2 = get<int>(o, "p2");
  c.outputs.position_rows = get<int>(o, "position_rows");
  c.outputs.o_star = get<Vec>(o, "o_star");
  c.outputs.o_star_z = get<double>(o, "o_star_z");
  c.outputs.rotation_star_t = get<Mat3>(o, "rotation_star_t");
  c.outputs.point_jacobian_body = get<Eigen::Matrix2d>(o, "point_jacobian_body");
  c.outputs.max_condition = get<double>(o, "max_condition");
  c.outputs.arm_columns = get<Eigen::VectorXi>(o, "arm_columns");
  c.reference = make_reference(table(d, "reference"));
  c.arm_reference = make_arm_reference(table(d, "arm_reference"));
  c.kp = get<Vec>(d, "kp"), c.kd = get<Vec>(d, "kd");
  const nb::dict r = table(d, "redundancy");
  c.redundancy.posture_kp = get<double>(r, "posture_kp");
  c.redundancy.posture_kd = get<double>(r, "posture_kd");
  c.redundancy.limit_gain = get<double>(r, "limit_gain");
  c.redundancy.damping = get<double>(r, "damping");
  c.redundancy.singular_condition = get<double>(r, "singular_condition");
  c.redundancy.posture = get<Vec>(r, "posture");
  c.redundancy.limit_low = get<Vec>(r, "limit_low");
  c.redundancy.limit_high = get<Vec>(r, "limit_high");
  c.observe_applied = get<bool>(d, "observe_applied");
  if (!d["observer"].is_none()) {
    const nb::dict b = table(d, "observer");
    auto observer = std::make_unique<Observer>();
    observer->momentum = get<bool>(b, "momentum");
    observer->order = get<int>(b, "order");
    observer->blend = get<Vec>(b, "blend");
    observer->inv_dt = get<double>(b, "inv_dt");
    const Vec zero = Vec::Zero(reduction.k());
    observer->estimate = observer->first_stage = zero;
    c.observer = std::move(observer);
  }
}

std::unique_ptr<Sensors> make_sensors(const nb::dict &d, int k) {
  auto s = std::make_unique<Sensors>();
  s->quantized = flags(d, "quantized");
  s->continuous = flags(d, "continuous");
  s->step = get<Vec>(d, "step"), s->divisor = get<Vec>(d, "divisor");
  s->position_noise = get<Vec>(d, "position_noise"), s->velocity_noise = get<Vec>(d, "velocity_noise");
  s->any_position_noise = s->position_noise.any();
  s->any_velocity_noise = s->velocity_noise.any();
  s->external = get<bool>(d, "external");
  s->pose_noise = get<Vec3>(d, "pose_noise");
  s->filter_blend = get<double>(d, "filter_blend");
  s->dt = get<double>(d, "dt");
  s->twist = get<Mat>(d, "twist");
  s->wrapped = get<Vec>(d, "wrapped"), s->angles_true = get<Vec>(d, "angles_true");
  s->angles = get<Vec>(d, "angles"), s->rates = get<Vec>(d, "rates");
  s->pose = get<Vec3>(d, "pose");
  const nb::list line_q = get<nb::list>(d, "line_q"), line_eta = get<nb::list>(d, "line_eta");
  for (nb::handle h : line_q) s->line_q.push_back(nb::cast<Vec>(h));
  for (nb::handle h : line_eta) s->line_eta.push_back(nb::cast<Vec>(h));
  if (s->line_q.empty() || s->line_q.size() != s->line_eta.size() || s->step.size() != k)
    throw std::invalid_argument("inconsistent sensor settings");
  return s;
}

using Array = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

/// A Simulation with the Python objects it writes into kept alive.
struct PySimulation {
  std::shared_ptr<Robot> plant_robot, nominal_robot;
  Simulation sim;
  std::vector<nb::object> keep;
};

std::unique_ptr<PySimulation> make_simulation(std::shared_ptr<Robot> plant, std::shared_ptr<Robot> nominal,
                                              const nb::dict &reduction, const nb::dict &controller,
                                              const nb::list &disturbance, nb::object sensors,
                                              nb::object actuators, nb::object friction, const nb::dict &timing,
                                              const Vec &q0, const Vec &eta0) {
  auto py = std::make_unique<PySimulation>();
  py->plant_robot = plant, py->nominal_robot = nominal;
  Simulation &s = py->sim;
  const Reduction r = make_reduction(reduction);
  if (r.S.rows() != plant->nv() || r.S.rows() != nominal->nv() || q0.size() != plant->nq() ||
      eta0.size() != r.k())
    throw std::invalid_argument("the state and the reduction do not fit the models");
  s.plant.robot = plant.get();
  s.plant.reduction = r;
  setup_controller(s.controller, *nominal, controller, r);
  s.disturbance = make_disturbance(disturbance);
  if (!sensors.is_none()) s.sensors = make_sensors(nb::cast<nb::dict>(sensors), r.k());
  if (!actuators.is_none()) {
    const nb::dict a = nb::cast<nb::dict>(actuators);
    s.actuators = std::make_unique<Actuators>();
    s.actuators->limits = get<Vec>(a, "limits");
    s.actuators->blend = get<double>(a, "blend");
    s.actuators->lagged = Vec::Zero(r.k());
  }
  if (!friction.is_none()) {
    const nb::dict f = nb::cast<nb::dict>(friction);
    s.friction = std::make_unique<Friction>();
    s.friction->viscous = get<Vec>(f, "viscous");
    s.friction->coulomb = get<Vec>(f, "coulomb");
    s.friction->smoothing_speed = get<double>(f, "smoothing_speed");
  }
  s.dt_control = get<double>(timing, "dt_control");
  s.dt_plant = get<double>(timing, "dt_plant");
  s.substeps = get<int>(timing, "substeps");
  s.n_samples = get<long>(timing, "n_samples");
  s.blow_up_speed = get<double>(timing, "blow_up_speed");
  s.start(q0, eta0);
  return py;
}

/// The next window of samples [first, first + rows): the arrays it is
/// recorded into (at least `rows` rows each) and, with sensors, the noise of
/// its readings (one row per sample after the first of the run).
void set_window(PySimulation &py, const nb::dict &buffers, long first, long rows, nb::object noise) {
  Simulation &s = py.sim;
  if (first != s.samples || rows < 1 || first + rows > s.n_samples)
    throw std::invalid_argument("the window does not start at the next sample or runs past the end");
  std::vector<nb::object> keep;
  auto buffer = [&](const char *key) -> double * {
    nb::object obj = buffers[key];
    const Array array = nb::cast<Array>(obj);
    if (array.ndim() < 1 || static_cast<long>(array.shape(0)) < rows)
      throw std::invalid_argument(std::string("the window's array '") + key + "' has fewer rows than the window");
    keep.push_back(obj);
    return array.data();
  };
  Recording rec;
  rec.t = buffer("t"), rec.q = buffer("q"), rec.eta = buffer("eta"), rec.tau = buffer("tau");
  rec.tau_commanded = buffer("tau_commanded"), rec.friction = buffer("friction");
  rec.q_measured = buffer("q_measured"), rec.eta_measured = buffer("eta_measured"), rec.d = buffer("d");
  rec.d_hat = buffer("d_hat"), rec.ee = buffer("ee"), rec.ee_des = buffer("ee_des");
  rec.y = buffer("y"), rec.y_des = buffer("y_des");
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
  s.recording = rec;
  py.keep = std::move(keep);
}

JointSpec make_joint(nb::handle h) {
  const nb::dict d = nb::cast<nb::dict>(h);
  JointSpec j;
  j.type = get<std::string>(d, "type");
  j.parent = get<int>(d, "parent");
  j.placement = get<Eigen::Matrix4d>(d, "placement");
  j.axis = get<Vec3>(d, "axis");
  j.mass = get<double>(d, "mass");
  j.lever = get<Vec3>(d, "lever");
  j.inertia = get<Mat3>(d, "inertia");
  return j;
}

/// Mean wall time [us] of each call of the Robot interface over `repeats` calls.
nb::dict time_calls(const Robot &r, const Vec &q, const Vec &v, int repeats) {
  using clock = std::chrono::steady_clock;
  auto data = r.make_data();
  Mat M;
  Vec b, drift, out;
  EndEffectorMotion motion;
  volatile double sink = 0.0;
  auto time = [&](auto &&call) {
    call();
    const auto start = clock::now();
    for (int i = 0; i < repeats; ++i) call();
    return std::chrono::duration<double, std::micro>(clock::now() - start).count() / repeats;
  };
  nb::dict result;
  result["mass_and_bias"] = time([&] { r.mass_and_bias(*data, q, v, M, b); sink = sink + M(0, 0); });
  result["end_effector_motion_and_drift"] = time([&] {
    r.end_effector_motion(*data, q, v, motion, &drift);
    sink = sink + drift[0];
  });
  result["end_effector_motion"] = time([&] { r.end_effector_motion(*data, q, v, motion); sink = sink + motion.position[0]; });
  result["end_effector_position"] = time([&] { sink = sink + r.end_effector_position(*data, q)[0]; });
  result["integrate"] = time([&] { r.integrate(q, v, out); sink = sink + out[0]; });
  return result;
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "mobman_pin's compiled closed loop (see mobman_pin/core.py)";
  nb::class_<Robot>(m, "Robot")
    .def("__init__",
         [](Robot *self, const nb::list &joints, int ee_parent, const Eigen::Matrix4d &ee_placement,
            const Vec3 &gravity, const Vec &armature) {
           std::vector<JointSpec> specs;
           for (nb::handle h : joints) specs.push_back(make_joint(h));
           new (self) Robot(specs, ee_parent, ee_placement, gravity, armature);
         },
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
    .def("time_calls", &time_calls, "q"_a, "v"_a, "repeats"_a,
         "Median-free mean time [us] of each Pinocchio call the loop makes, timed in C++ (benchmarks/core.py).");

  nb::class_<PySimulation>(m, "Simulation")
    .def(nb::new_(&make_simulation), "plant"_a, "nominal"_a, "reduction"_a, "controller"_a, "disturbance"_a,
         "sensors"_a.none(), "actuators"_a.none(), "friction"_a.none(), "timing"_a, "q0"_a, "eta0"_a)
    .def("set_window", &set_window, "buffers"_a, "first"_a, "rows"_a, "noise"_a.none(),
         "Record the samples [first, first + rows) into buffers (advance returns when they are done).")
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
    .def_prop_ro("observer_state",
                 [](const PySimulation &p) {
                   const Observer *o = p.sim.controller.observer.get();
                   if (!o) throw std::invalid_argument("the controller has no observer");
                   const Vec &previous = o->momentum ? o->previous_momentum_term : o->previous_eta;
                   return std::make_tuple(o->estimate, o->first_stage, previous, o->has_previous);
                 },
                 "(estimate, first stage, the last sample's term, whether there is one): the observer's state.");

  m.attr("SOURCE_DIGEST") = MOBMAN_SOURCE_DIGEST;
  m.attr("RUNNING") = static_cast<int>(Simulation::kRunning);
  m.attr("COMPLETED") = static_cast<int>(Simulation::kCompleted);
  m.attr("DIVERGED") = static_cast<int>(Simulation::kDiverged);
  m.attr("BAD_TORQUE") = static_cast<int>(Simulation::kBadTorque);
  m.attr("SINGULAR") = static_cast<int>(Simulation::kSingular);
}
