"""Hypothesis strategies for valid scenarios, across what the compiled core implements.

:func:`scenario_tables` draws TOML-shaped tables (as a scenario file holds
them) and :func:`scenarios` the :class:`~mobman_pin.scenario.files.Scenario` built
from them with ``scenario_from_table``, so every draw passes the records' own
validation. A draw covers, independently:

- the robot: the paper's 2-joint planar arm, a square 3-joint spatial arm
  (``conftest.spatial_arm_urdf``; its URDF path is an argument, since the
  file is written by a fixture) or TIAGo's 7-joint redundant arm (as the
  ``tiago`` fixture loads it), with position outputs, or pose on TIAGo;
- the reference (circle, figure eight, line), the arm reference (hold, or an
  arm circle in each plane the outputs have: xy on the planar arm, xy, xz
  and yz on the others), the PD gains, the redundancy settings (damping and
  the condition at which it switches on);
- the observer (off, momentum, literal; order 1 or 2; the paper's or drawn
  gains) and the disturbance (none, vibratory, impact with rectangular or
  half-sine pulses, combined);
- the model uncertainty, and the physical robot's parts: sensors without
  quantization (``counts = 0``: encoders round to a count, a discontinuous
  map that tests/test_core.py compares separately) with noise, filtered
  rates, a delay, odometry or an external pose; actuators with a lag and
  limits; viscous and Coulomb friction;
- the timing: dt_control of 1 or 2 ms, dt_plant = dt_control / n for n in
  1..4, and short runs (``max_samples`` control periods at most).

Values are drawn where the closed loop stays well behaved over a short run
(initial errors below a metre, arm angles away from singular ones, torques a
robot can take), so most draws complete; a run that diverges anyway must do
so the same way on both backends.
"""

from __future__ import annotations

import math

from hypothesis import strategies as st

from mobman_pin.scenario.files import scenario_from_table, set_key
from mobman_pin.scenario.records import Scenario

TIAGO_WHEELS = ("wheel_right_joint", "wheel_left_joint")
TIAGO_ARM = tuple(f"arm_{i}_joint" for i in range(1, 8))
SPATIAL_ARM = ("arm_joint_1", "arm_joint_2", "arm_joint_3")
ROBOT_KINDS = ("paper", "spatial", "tiago")

#: TIAGo's start in tiago_circle.toml, inside every joint limit.
TIAGO_START_ARM = (1.0, 0.0, -1.0, 1.5, 0.0, 0.5, 0.0)
#: A TIAGo arm configuration near a wrist singularity for the pose output:
#: arm_6_joint at 0 aligns arm_5 and arm_7, cond(Phi_r) is about 1.5e3 (found
#: by scanning the wrist angles from TIAGO_START_ARM; tests/test_parity.py
#: checks that the damped inverse switches on from it).
TIAGO_NEAR_SINGULAR_ARM = (1.0, 0.0, -1.0, 1.5, 0.0, 0.0, 0.0)


def robot_table(kind: str, spatial_urdf: str | None = None) -> dict:
    """The ``[robot]`` table of a robot kind ("paper", "spatial", "tiago")."""
    if kind == "paper":
        return {}
    if kind == "spatial":
        if spatial_urdf is None:
            raise ValueError("the spatial arm needs its URDF path (conftest.spatial_arm_urdf writes one)")
        return {"urdf": str(spatial_urdf), "arm": list(SPATIAL_ARM)}
    if kind == "tiago":
        return {"urdf": "tiago", "wheels": list(TIAGO_WHEELS), "arm": list(TIAGO_ARM), "end_effector": "arm_tool_link"}
    raise ValueError(f"unknown robot kind {kind!r}; one of {ROBOT_KINDS}")


def arm_count(kind: str) -> int:
    return {"paper": 2, "spatial": 3, "tiago": 7}[kind]


def arm_planes(kind: str, output: str) -> tuple[str, ...]:
    """The arm-circle planes a robot's outputs have (z needs 3 position rows)."""
    return ("xy",) if kind == "paper" else ("xy", "xz", "yz")


def base_table(kind: str, spatial_urdf: str | None = None, duration: float = 0.3, **values) -> dict:
    """A short, quiet scenario table for one robot, then ``values`` set by
    dotted key (``{"disturbance.kind": "impact"}``): the explicit cases of
    tests/test_parity.py start here."""
    table: dict = {"name": f"parity_{kind}", "duration": duration, "robot": robot_table(kind, spatial_urdf)}
    if kind == "spatial":
        table["initial"] = {"arm": [0.2, -0.6, 1.2]}
    elif kind == "tiago":
        table["initial"] = {"base": [6.3, 3.4, math.pi / 2], "arm": list(TIAGO_START_ARM)}
        table["reference"] = {"kind": "circle", "center": [3.6, 3.6], "radius": 2.4, "angular_rate": 0.25}
    for key, value in values.items():
        set_key(table, key, value)
    return table


# ----------------------------------------------------------------- helpers
def _float(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _per_joint(draw, k: int, lo: float, hi: float, allow_zero: bool = True):
    """One number for every joint, or one per joint (k), or 0."""
    shape = draw(st.sampled_from(("zero", "one", "each") if allow_zero else ("one", "each")))
    if shape == "zero":
        return 0.0
    if shape == "one":
        return draw(_float(lo, hi))
    return draw(st.lists(_float(lo, hi), min_size=k, max_size=k))


def _reference(draw) -> tuple[dict, tuple[float, float]]:
    """A reference table and its position at t = 0."""
    kind = draw(st.sampled_from(("circle", "figure_eight", "line")))
    center = [draw(_float(-5.0, 5.0)), draw(_float(-5.0, 5.0))]
    if kind == "circle":
        radius, phase = draw(_float(0.5, 3.0)), draw(_float(-math.pi, math.pi))
        table = {
            "kind": kind,
            "center": center,
            "radius": radius,
            "angular_rate": draw(_float(0.1, 1.0)),
            "phase": phase,
        }
        return table, (center[0] + radius * math.cos(phase), center[1] + radius * math.sin(phase))
    if kind == "figure_eight":
        return {
            "kind": kind,
            "center": center,
            "size": draw(_float(0.5, 3.0)),
            "angular_rate": draw(_float(0.1, 0.8)),
        }, tuple(center)
    velocity = [draw(_float(-0.6, 0.6)), draw(_float(-0.6, 0.6))]
    return {"kind": kind, "start": center, "velocity": velocity}, tuple(center)


def _initial_arm(draw, kind: str) -> list[float]:
    # th_1 is where th* keeps it (the shoulder's direction is free): it must
    # leave o* well ahead of the wheel axle, or Phi_v is nearly singular
    if kind == "paper":  # planar: theta2 away from 0 and pi (singular), th*_2 = +-pi/2 on its side
        side = draw(st.sampled_from((1.0, -1.0)))
        return [side * draw(_float(-1.2, 0.4)), side * draw(_float(0.5, 2.2))]
    if kind == "spatial":  # the elbow away from straight, the wrist point off the shoulder axis
        return [draw(_float(-1.0, 1.0)), draw(_float(-1.0, 0.4)), draw(_float(0.5, 2.0))]
    start = list(TIAGO_START_ARM)
    lows = (0.05, -1.5, -3.4, -0.3, -2.0, -1.3, -2.0)
    highs = (2.7, 1.0, 1.5, 2.3, 2.0, 1.3, 2.0)
    return [min(max(a + draw(_float(-0.3, 0.3)), lo), hi) for a, lo, hi in zip(start, lows, highs)]


def _disturbance(draw, samples: int, dt: float, scale: float) -> dict:
    """None, vibratory, impact (either shape) or combined, within the run."""
    duration = samples * dt

    def vibratory():
        n = draw(st.integers(1, 3))
        return {
            "amplitudes": [draw(_float(-1.0, 1.0)) * scale for _ in range(n)],
            "frequencies": [draw(_float(0.5, 8.0)) for _ in range(n)],
            "phases": [draw(_float(-math.pi, math.pi)) for _ in range(n)],
        }

    def impact():
        instants = sorted(draw(st.lists(_float(0.0, 0.9 * duration), min_size=1, max_size=3)))
        return {
            "instants": instants,
            "amplitude": draw(_float(-4.0, 4.0)) * scale,
            "duration": draw(_float(0.005, 0.15)),
            "shape": draw(st.sampled_from(("rectangle", "half_sine"))),
        }

    kind = draw(st.sampled_from(("none", "vibratory", "impact", "combined")))
    if kind == "none":
        return {"kind": "none"}
    if kind == "vibratory":
        return {"kind": kind, **vibratory()}
    if kind == "impact":
        return {"kind": kind, **impact()}
    return {"kind": "combined", "vibratory": vibratory(), "impact": impact()}


@st.composite
def scenario_tables(
    draw, spatial_urdf: str | None = None, max_samples: int = 400, robots: tuple[str, ...] = ROBOT_KINDS
) -> dict:
    """Valid scenario tables (see the module's docstring). The spatial arm is
    drawn only when its URDF path is given."""
    kinds = tuple(r for r in robots if r != "spatial" or spatial_urdf is not None)
    kind = draw(st.sampled_from(kinds))
    n_arm = arm_count(kind)
    k = 2 + n_arm
    output = draw(st.sampled_from(("position", "pose"))) if kind == "tiago" else "position"
    rows = 2 if kind == "paper" else (6 if output == "pose" else 3)
    p = 2 + rows

    dt = draw(st.sampled_from((1e-3, 2e-3)))
    substeps = draw(st.integers(1, 4))
    samples = draw(st.integers(50, max_samples if dt == 1e-3 else max_samples // 2))
    table: dict = {
        "name": "drawn",
        "duration": samples * dt,
        "dt_control": dt,
        "dt_plant": dt / substeps,
        "robot": robot_table(kind, spatial_urdf),
        "task": {"output": output},
    }

    reference, start = _reference(draw)
    table["reference"] = reference
    offset, bearing = draw(_float(0.0, 1.0)), draw(_float(-math.pi, math.pi))
    table["initial"] = {
        "base": [
            start[0] + offset * math.cos(bearing),
            start[1] + offset * math.sin(bearing),
            draw(_float(-math.pi, math.pi)),
        ],
        "wheels": [draw(_float(-math.pi, math.pi)), draw(_float(-math.pi, math.pi))],
        "arm": _initial_arm(draw, kind),
        "eta": draw(st.one_of(st.just([]), st.lists(_float(-0.5, 0.5), min_size=k, max_size=k))),
    }
    if draw(st.booleans()):
        table["arm_reference"] = {"kind": "hold"}
    else:
        table["arm_reference"] = {
            "kind": "circle",
            "radius": draw(_float(0.01, 0.08)),
            "angular_rate": draw(_float(-2.0, 2.0)),
            "plane": draw(st.sampled_from(arm_planes(kind, output))),
            "phase": draw(_float(-math.pi, math.pi)),
        }
    if draw(st.booleans()):
        table["controller"] = {
            "kp": _per_joint(draw, p, 50.0, 150.0, allow_zero=False),
            "kd": _per_joint(draw, p, 30.0, 90.0, allow_zero=False),
        }
    if kind == "tiago":
        table["redundancy"] = {
            "damping": draw(_float(0.01, 0.2)),
            "singular_condition": draw(st.sampled_from((1e3, 100.0, 20.0, 3.0))),
            "posture_kp": draw(_float(5.0, 50.0)),
            "posture_kd": draw(_float(2.0, 20.0)),
            "limit_margin": draw(_float(0.0, 0.2)),
            "limit_gain": draw(_float(0.0, 200.0)),
        }

    form = draw(st.sampled_from(("off", "momentum", "literal")))
    observer: dict = {"form": form, "order": draw(st.sampled_from((1, 2)))}
    if form != "off" and draw(st.booleans()):  # l_i dt_control <= 0.3: well inside the sampled observer's range
        observer["gains"] = draw(st.lists(_float(10.0, 0.3 / dt), min_size=k, max_size=k))
    table["observer"] = observer
    scale = 0.5 if kind == "tiago" else 1.0  # TIAGo's wrist joints are light (arm_5_joint takes 3 N m)
    table["disturbance"] = _disturbance(draw, samples, dt, scale)
    table["uncertainty"] = {
        "base_mass_scale": draw(_float(0.8, 1.3)),
        "arm_mass_scale": draw(_float(0.8, 1.4)),
        "payload": draw(_float(0.0, 0.5 if kind == "tiago" else 1.0)),
    }

    # Latency (the sensors' delay and rate filter, the actuators' lag, half a
    # period of hold) costs the PD loop phase at its crossover near Kd: the
    # physical robot's scenarios run with about 5 ms; past about 10 ms the loop
    # rings and its torques grow without bound, so the draws stay within 6 ms
    latency = 0.5 * dt
    if draw(st.booleans()):
        delay = draw(st.integers(0, int(3e-3 / dt)))
        latency += delay * dt
        cutoff = draw(st.sampled_from((0.0, 100.0, 300.0) if latency <= 3e-3 else (0.0, 300.0)))
        latency += 1.0 / (2.0 * math.pi * cutoff) if cutoff else 0.0
        sensors = {
            "enabled": True,
            "counts": 0,
            "velocity_cutoff": cutoff,
            "position_noise": _per_joint(draw, k, 0.0, 1e-4),
            "velocity_noise": _per_joint(draw, k, 0.0, 1e-3),
            "delay": delay,
            "pose": draw(st.sampled_from(("odometry", "external"))),
            "seed": draw(st.integers(0, 2**31)),
        }
        if sensors["pose"] == "external":
            sensors["pose_noise"] = [draw(_float(0.0, 1e-3)), draw(_float(0.0, 1e-3)), draw(_float(0.0, 1e-3))]
        table["sensors"] = sensors
    if draw(st.booleans()):
        # limits far below what the initial error asks for leave the loop
        # out of control for most of a short run, the arm free to be flung
        # through a singular configuration: no lower than the URDFs' own
        limits = draw(
            st.one_of(
                st.sampled_from(("none", "urdf")),
                st.lists(_float(5.0 if kind == "tiago" else 10.0, 40.0), min_size=k, max_size=k),
            )
        )
        lags = [lag for lag in (0.0, 0.001, 0.002, 0.003, 0.005) if latency + lag <= 6e-3]
        table["actuators"] = {"limits": limits, "lag": draw(st.sampled_from(lags))}
    if draw(st.booleans()):
        table["friction"] = {
            "viscous": _per_joint(draw, k, 0.0, 0.1),
            "coulomb": _per_joint(draw, k, 0.0, 0.4),
            "smoothing_speed": draw(_float(0.01, 0.2)),
        }
    return table


def scenarios(
    spatial_urdf: str | None = None, max_samples: int = 400, robots: tuple[str, ...] = ROBOT_KINDS
) -> st.SearchStrategy[Scenario]:
    """Valid :class:`Scenario` records (``scenario_from_table`` of
    :func:`scenario_tables`)."""
    return scenario_tables(spatial_urdf, max_samples, robots).map(scenario_from_table)


def scenario_of(kind: str, spatial_arm_file, **values) -> Scenario:
    """The record of :func:`base_table` with ``values`` set (one feature's case)."""
    return scenario_from_table(base_table(kind, str(spatial_arm_file), **values))


#: Two half-sine pulses of 5 N m, 0.1 s each: the impacts' second shape.
HALF_SINE = {
    "disturbance.kind": "impact",
    "disturbance.instants": [0.05, 0.2],
    "disturbance.amplitude": 5.0,
    "disturbance.duration": 0.1,
    "disturbance.shape": "half_sine",
}
