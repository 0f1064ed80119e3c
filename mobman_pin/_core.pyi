"""mobman_pin's compiled closed loop (see mobman_pin/compiled/bridge.py)"""

from collections.abc import Sequence
import enum
from typing import Annotated

import numpy
from numpy.typing import NDArray


class JointSpec:
    def __init__(self) -> None: ...

    @property
    def type(self) -> str: ...

    @type.setter
    def type(self, arg: str, /) -> None: ...

    @property
    def parent(self) -> int: ...

    @parent.setter
    def parent(self, arg: int, /) -> None: ...

    @property
    def placement(self) -> Annotated[NDArray[numpy.float64], dict(shape=(4, 4), order='F')]: ...

    @placement.setter
    def placement(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(4, 4), order='F')], /) -> None: ...

    @property
    def axis(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')]: ...

    @axis.setter
    def axis(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')], /) -> None: ...

    @property
    def mass(self) -> float: ...

    @mass.setter
    def mass(self, arg: float, /) -> None: ...

    @property
    def lever(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')]: ...

    @lever.setter
    def lever(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')], /) -> None: ...

    @property
    def inertia(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3, 3), order='F')]: ...

    @inertia.setter
    def inertia(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3, 3), order='F')], /) -> None: ...

class Robot:
    def __init__(self, joints: Sequence[JointSpec], end_effector_parent: int, end_effector_placement: Annotated[NDArray[numpy.float64], dict(shape=(4, 4), order='F')], gravity: Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')], armature: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> None: ...

    @property
    def nq(self) -> int: ...

    @property
    def nv(self) -> int: ...

    def joint_layout(self) -> list[tuple[int, int]]: ...

    def mass_and_bias(self, arg0: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], arg1: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> tuple[Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]]: ...

    def momentum_drift(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], v: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """C(q, v)^T v - g(q) (nv,), as the observer gets it"""

    def end_effector_position(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')]: ...

    def ground_wrenches(self, Q: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Eta: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Torque: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], S: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]:
        """
        Per sample: the root joint's spatial force (linear, angular) and the generalized force's base rows, (N, 9), at the rolling plant's acceleration (mobman_pin/sim/ground.py)
        """

    def forward_dynamics(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], eta: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], torque: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], S: Annotated[NDArray[numpy.float64], dict(shape=(None, None), writable=False)]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """
        etadot = M~^-1 (torque - S^T b) (k,), eq. 5, torque = tau + d in eta order (MobileManipulator.state_derivative's etadot)
        """

    def forward_dynamics_derivatives(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], eta: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], torque: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], S: Annotated[NDArray[numpy.float64], dict(shape=(None, None), writable=False)]) -> tuple:
        """
        (etadot, detadot_dq, detadot_deta, detadot_dtau) at (q, eta) under torque = tau + d: mobman_pin/model/derivatives.py's forward_dynamics_derivatives
        """

    def euler_step_derivatives(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], eta: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], torque: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], dt: float, S: Annotated[NDArray[numpy.float64], dict(shape=(None, None), writable=False)]) -> tuple:
        """
        (q+, eta+, Fx, Fu, etadot, detadot_dq, detadot_deta, detadot_dtau) of one symplectic Euler step: mobman_pin/model/derivatives.py's euler_step_derivatives
        """

    def time_derivatives(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], eta: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], torque: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], S: Annotated[NDArray[numpy.float64], dict(shape=(None, None), writable=False)], dt: float, repeats: int) -> dict:
        """
        Mean time [us] of forward_dynamics, forward_dynamics_derivatives, euler_step_derivatives, computeRNEADerivatives alone (rnea_derivatives) and the compiled plant's forward dynamics (plant_derivative), timed in C++ (benchmarks/derivatives.py).
        """

    def time_calls(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], v: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], repeats: int) -> dict:
        """
        Median-free mean time [us] of each Pinocchio call the loop makes, timed in C++ (benchmarks/core.py).
        """

class Reduction:
    def __init__(self) -> None: ...

    @property
    def S(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @S.setter
    def S(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], /) -> None: ...

    @property
    def q_index(self) -> Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')]: ...

    @q_index.setter
    def q_index(self, arg: Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def q_neutral(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @q_neutral.setter
    def q_neutral(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def continuous(self) -> Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')]: ...

    @continuous.setter
    def continuous(self, arg: Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')], /) -> None: ...

class ReferenceKind(enum.Enum):
    circle = 0

    figure_eight = 1

    line = 2

class PlanarReference:
    def __init__(self) -> None: ...

    @property
    def kind(self) -> ReferenceKind: ...

    @kind.setter
    def kind(self, arg: ReferenceKind, /) -> None: ...

    @property
    def radius(self) -> float: ...

    @radius.setter
    def radius(self, arg: float, /) -> None: ...

    @property
    def rate(self) -> float: ...

    @rate.setter
    def rate(self, arg: float, /) -> None: ...

    @property
    def phase(self) -> float: ...

    @phase.setter
    def phase(self, arg: float, /) -> None: ...

    @property
    def size(self) -> float: ...

    @size.setter
    def size(self, arg: float, /) -> None: ...

    @property
    def center(self) -> Annotated[NDArray[numpy.float64], dict(shape=(2), order='C')]: ...

    @center.setter
    def center(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(2), order='C')], /) -> None: ...

    @property
    def start(self) -> Annotated[NDArray[numpy.float64], dict(shape=(2), order='C')]: ...

    @start.setter
    def start(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(2), order='C')], /) -> None: ...

    @property
    def velocity(self) -> Annotated[NDArray[numpy.float64], dict(shape=(2), order='C')]: ...

    @velocity.setter
    def velocity(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(2), order='C')], /) -> None: ...

class ArmReference:
    def __init__(self) -> None: ...

    @property
    def hold(self) -> bool: ...

    @hold.setter
    def hold(self, arg: bool, /) -> None: ...

    @property
    def radius(self) -> float: ...

    @radius.setter
    def radius(self, arg: float, /) -> None: ...

    @property
    def rate(self) -> float: ...

    @rate.setter
    def rate(self, arg: float, /) -> None: ...

    @property
    def phase(self) -> float: ...

    @phase.setter
    def phase(self, arg: float, /) -> None: ...

    @property
    def first(self) -> int: ...

    @first.setter
    def first(self, arg: int, /) -> None: ...

    @property
    def second(self) -> int: ...

    @second.setter
    def second(self, arg: int, /) -> None: ...

class DisturbanceKind(enum.Enum):
    sines = 0

    pulses = 1

class DisturbancePart:
    def __init__(self) -> None: ...

    @property
    def kind(self) -> DisturbanceKind: ...

    @kind.setter
    def kind(self, arg: DisturbanceKind, /) -> None: ...

    @property
    def amplitudes(self) -> list[float]: ...

    @amplitudes.setter
    def amplitudes(self, arg: Sequence[float], /) -> None: ...

    @property
    def frequencies(self) -> list[float]: ...

    @frequencies.setter
    def frequencies(self, arg: Sequence[float], /) -> None: ...

    @property
    def phases(self) -> list[float]: ...

    @phases.setter
    def phases(self, arg: Sequence[float], /) -> None: ...

    @property
    def instants(self) -> list[float]: ...

    @instants.setter
    def instants(self, arg: Sequence[float], /) -> None: ...

    @property
    def amplitude(self) -> float: ...

    @amplitude.setter
    def amplitude(self, arg: float, /) -> None: ...

    @property
    def duration(self) -> float: ...

    @duration.setter
    def duration(self, arg: float, /) -> None: ...

    @property
    def half_sine(self) -> bool: ...

    @half_sine.setter
    def half_sine(self, arg: bool, /) -> None: ...

class Outputs:
    def __init__(self) -> None: ...

    @property
    def pose(self) -> bool: ...

    @pose.setter
    def pose(self, arg: bool, /) -> None: ...

    @property
    def p2(self) -> int: ...

    @p2.setter
    def p2(self, arg: int, /) -> None: ...

    @property
    def position_rows(self) -> int: ...

    @position_rows.setter
    def position_rows(self, arg: int, /) -> None: ...

    @property
    def o_star(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @o_star.setter
    def o_star(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def o_star_z(self) -> float: ...

    @o_star_z.setter
    def o_star_z(self, arg: float, /) -> None: ...

    @property
    def rotation_star_t(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3, 3), order='F')]: ...

    @rotation_star_t.setter
    def rotation_star_t(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3, 3), order='F')], /) -> None: ...

    @property
    def point_jacobian_body(self) -> Annotated[NDArray[numpy.float64], dict(shape=(2, 2), order='F')]: ...

    @point_jacobian_body.setter
    def point_jacobian_body(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(2, 2), order='F')], /) -> None: ...

    @property
    def max_condition(self) -> float: ...

    @max_condition.setter
    def max_condition(self, arg: float, /) -> None: ...

    @property
    def arm_columns(self) -> Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')]: ...

    @arm_columns.setter
    def arm_columns(self, arg: Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')], /) -> None: ...

class Redundancy:
    def __init__(self) -> None: ...

    @property
    def posture_kp(self) -> float: ...

    @posture_kp.setter
    def posture_kp(self, arg: float, /) -> None: ...

    @property
    def posture_kd(self) -> float: ...

    @posture_kd.setter
    def posture_kd(self, arg: float, /) -> None: ...

    @property
    def limit_gain(self) -> float: ...

    @limit_gain.setter
    def limit_gain(self, arg: float, /) -> None: ...

    @property
    def damping(self) -> float: ...

    @damping.setter
    def damping(self, arg: float, /) -> None: ...

    @property
    def singular_condition(self) -> float: ...

    @singular_condition.setter
    def singular_condition(self, arg: float, /) -> None: ...

    @property
    def posture(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @posture.setter
    def posture(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def limit_low(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @limit_low.setter
    def limit_low(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def limit_high(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @limit_high.setter
    def limit_high(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

class Observer:
    def __init__(self) -> None: ...

    @property
    def momentum(self) -> bool: ...

    @momentum.setter
    def momentum(self, arg: bool, /) -> None: ...

    @property
    def order(self) -> int: ...

    @order.setter
    def order(self, arg: int, /) -> None: ...

    @property
    def blend(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @blend.setter
    def blend(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def inv_dt(self) -> float: ...

    @inv_dt.setter
    def inv_dt(self, arg: float, /) -> None: ...

class PIDLaw:
    def __init__(self) -> None: ...

    @property
    def kp(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @kp.setter
    def kp(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def kd(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @kd.setter
    def kd(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def ki(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @ki.setter
    def ki(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def integral_limit(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @integral_limit.setter
    def integral_limit(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def dt(self) -> float: ...

    @dt.setter
    def dt(self, arg: float, /) -> None: ...

class SlidingModeLaw:
    def __init__(self) -> None: ...

    @property
    def slope(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @slope.setter
    def slope(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def gain(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @gain.setter
    def gain(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def layer(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @layer.setter
    def layer(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

class SuperTwistingLaw:
    def __init__(self) -> None: ...

    @property
    def slope(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @slope.setter
    def slope(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def k1(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @k1.setter
    def k1(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def k2(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @k2.setter
    def k2(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def dt(self) -> float: ...

    @dt.setter
    def dt(self, arg: float, /) -> None: ...

class TimeDelayLaw:
    def __init__(self) -> None: ...

    @property
    def kp(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @kp.setter
    def kp(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def kd(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @kd.setter
    def kd(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def m_bar(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @m_bar.setter
    def m_bar(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def m_bar_scale(self) -> float: ...

    @m_bar_scale.setter
    def m_bar_scale(self, arg: float, /) -> None: ...

    @property
    def dt(self) -> float: ...

    @dt.setter
    def dt(self, arg: float, /) -> None: ...

class ADRCLaw:
    def __init__(self) -> None: ...

    @property
    def omega_c(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @omega_c.setter
    def omega_c(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def eso_transition(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @eso_transition.setter
    def eso_transition(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], /) -> None: ...

    @property
    def eso_input(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @eso_input.setter
    def eso_input(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def eso_gain(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @eso_gain.setter
    def eso_gain(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], /) -> None: ...

    @property
    def dt(self) -> float: ...

    @dt.setter
    def dt(self, arg: float, /) -> None: ...

class ControllerSettings:
    def __init__(self) -> None: ...

    @property
    def outputs(self) -> Outputs: ...

    @outputs.setter
    def outputs(self, arg: Outputs, /) -> None: ...

    @property
    def reference(self) -> PlanarReference: ...

    @reference.setter
    def reference(self, arg: PlanarReference, /) -> None: ...

    @property
    def arm_reference(self) -> ArmReference: ...

    @arm_reference.setter
    def arm_reference(self, arg: ArmReference, /) -> None: ...

    @property
    def kp(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @kp.setter
    def kp(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def kd(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @kd.setter
    def kd(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def redundancy(self) -> Redundancy: ...

    @redundancy.setter
    def redundancy(self, arg: Redundancy, /) -> None: ...

    @property
    def observe_applied(self) -> bool: ...

    @observe_applied.setter
    def observe_applied(self, arg: bool, /) -> None: ...

    @property
    def observer(self) -> Observer | None: ...

    @observer.setter
    def observer(self, arg: Observer | None, /) -> None: ...

    @property
    def qp(self) -> QPSettings | None: ...

    @qp.setter
    def qp(self, arg: QPSettings | None, /) -> None: ...

    @property
    def law(self) -> PIDLaw | SlidingModeLaw | SuperTwistingLaw | TimeDelayLaw | ADRCLaw | None: ...

    @law.setter
    def law(self, arg: PIDLaw | SlidingModeLaw | SuperTwistingLaw | TimeDelayLaw | ADRCLaw | None, /) -> None: ...

class Sensors:
    def __init__(self) -> None: ...

    @property
    def step(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @step.setter
    def step(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def divisor(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @divisor.setter
    def divisor(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def position_noise(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @position_noise.setter
    def position_noise(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def velocity_noise(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @velocity_noise.setter
    def velocity_noise(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def external(self) -> bool: ...

    @external.setter
    def external(self, arg: bool, /) -> None: ...

    @property
    def pose_noise(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')]: ...

    @pose_noise.setter
    def pose_noise(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')], /) -> None: ...

    @property
    def filter_blend(self) -> float: ...

    @filter_blend.setter
    def filter_blend(self, arg: float, /) -> None: ...

    @property
    def dt(self) -> float: ...

    @dt.setter
    def dt(self, arg: float, /) -> None: ...

    @property
    def small_rotation(self) -> float: ...

    @small_rotation.setter
    def small_rotation(self, arg: float, /) -> None: ...

    @property
    def twist(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3, 2), order='F')]: ...

    @twist.setter
    def twist(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3, 2), order='F')], /) -> None: ...

    @property
    def wrapped(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @wrapped.setter
    def wrapped(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def angles_true(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @angles_true.setter
    def angles_true(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def angles(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @angles.setter
    def angles(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def rates(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @rates.setter
    def rates(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def pose(self) -> Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')]: ...

    @pose.setter
    def pose(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')], /) -> None: ...

    @property
    def line_q(self) -> list[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]]: ...

    @line_q.setter
    def line_q(self, arg: Sequence[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]], /) -> None: ...

    @property
    def line_eta(self) -> list[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]]: ...

    @line_eta.setter
    def line_eta(self, arg: Sequence[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]], /) -> None: ...

    @property
    def quantized(self) -> Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')]: ...

    @quantized.setter
    def quantized(self, arg: Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def continuous(self) -> Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')]: ...

    @continuous.setter
    def continuous(self, arg: Annotated[NDArray[numpy.int32], dict(shape=(None,), order='C')], /) -> None: ...

class Actuators:
    def __init__(self) -> None: ...

    @property
    def limits(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @limits.setter
    def limits(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def blend(self) -> float: ...

    @blend.setter
    def blend(self, arg: float, /) -> None: ...

class Friction:
    def __init__(self) -> None: ...

    @property
    def viscous(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @viscous.setter
    def viscous(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def coulomb(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @coulomb.setter
    def coulomb(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def smoothing_speed(self) -> float: ...

    @smoothing_speed.setter
    def smoothing_speed(self, arg: float, /) -> None: ...

class Timing:
    def __init__(self) -> None: ...

    @property
    def dt_control(self) -> float: ...

    @dt_control.setter
    def dt_control(self, arg: float, /) -> None: ...

    @property
    def dt_plant(self) -> float: ...

    @dt_plant.setter
    def dt_plant(self, arg: float, /) -> None: ...

    @property
    def substeps(self) -> int: ...

    @substeps.setter
    def substeps(self, arg: int, /) -> None: ...

    @property
    def n_samples(self) -> int: ...

    @n_samples.setter
    def n_samples(self, arg: int, /) -> None: ...

    @property
    def blow_up_speed(self) -> float: ...

    @blow_up_speed.setter
    def blow_up_speed(self, arg: float, /) -> None: ...

    @property
    def series_switch(self) -> float: ...

    @series_switch.setter
    def series_switch(self, arg: float, /) -> None: ...

class Simulation:
    def __init__(self, plant: Robot, nominal: Robot, reduction: Reduction, controller: ControllerSettings, disturbance: Sequence[DisturbancePart], sensors: Sensors | None, actuators: Actuators | None, friction: Friction | None, timing: Timing, q0: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], eta0: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> None: ...

    def set_window(self, buffers: Sequence[Annotated[NDArray[numpy.float64], dict(order='C', device='cpu')]], first: int, rows: int, noise: object | None) -> None:
        """
        Record the samples [first, first + rows) into buffers (advance returns when they are done).
        """

    def set_qp_window(self, active: Annotated[NDArray[numpy.float64], dict(order='C', device='cpu')], deficit: Annotated[NDArray[numpy.float64], dict(order='C', device='cpu')]) -> None:
        """
        Record the torque QP's active bounds (k,) and deficits (2,) of the window set last.
        """

    @property
    def unsolved_samples(self) -> int: ...

    def use_policy(self, policy: object, observe: object | None, step_type: object, torque: object, allocate: object) -> None:
        """
        Call the Python policy back once per control sample instead of the compiled controller.
        """

    def release_policy(self) -> None:
        """
        Drop the references to the Python policy (the run has ended): the garbage collector cannot see them.
        """

    def advance(self, budget: float) -> int: ...

    @property
    def samples(self) -> int: ...

    @property
    def q(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def eta(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def bad_tau(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def condition(self) -> float: ...

    @property
    def failed_q(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def failed_at(self) -> float: ...

    @property
    def damped_samples(self) -> int: ...

    @property
    def tau_previous(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """
        The torque [N m] the controller's observer takes as held over the last period.
        """

    @property
    def observer_state(self) -> tuple[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], bool]:
        """
        (estimate, first stage, the last sample's term, whether there is one): the observer's state.
        """

    @property
    def law_state(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """
        The control law's memory (empty for the PD outer loop or a law without one).
        """

class ControllerPolicy:
    def __init__(self, nominal: Robot, reduction: Reduction, controller: ControllerSettings) -> None:
        """
        The decoupling controller on the nominal model, from the settings a whole loop takes.
        """

    def set_outputs(self, arrays: Sequence[Annotated[NDArray[numpy.float64], dict(order='C', device='cpu')]]) -> None:
        """
        The arrays every step is written into: tau (k,), y (p,), y_des (p,), d_hat (k,), ee_des (3,), the observer's first stage (k,) and last sample's term (k,).
        """

    def compute(self, t: float, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], eta: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)]) -> float:
        """
        One control step at t [s] from (q, eta): 0, or cond(Phi_r) when Phi_r is singular (nothing written).
        """

    def observe_applied(self, tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)]) -> None:
        """
        The torque [N m] that reaches the plant over the coming period (kept when the observer uses it).
        """

    def reset(self) -> None:
        """
        Restart: no torque held, no damped sample, the observer's past forgotten.
        """

    def set_state(self, tau_previous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], damped_samples: int, observer: object | None) -> None:
        """
        Take a Python controller's state: (estimate, first stage, the last sample's term or None) of its observer.
        """

    @property
    def k(self) -> int: ...

    @property
    def p(self) -> int: ...

    @property
    def nq(self) -> int: ...

    @property
    def has_observer(self) -> bool: ...

    @property
    def damped_samples(self) -> int: ...

    @property
    def has_qp(self) -> bool: ...

    @property
    def unsolved_samples(self) -> int: ...

    @property
    def tau_previous(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """The torque [N m] the observer takes as held over the last period."""

    @property
    def observer_state(self) -> tuple[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], bool]:
        """
        (estimate, first stage, the last sample's term, whether there is one): the observer's state.
        """

    @property
    def law_state(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """
        The control law's memory (empty for the PD outer loop or a law without one).
        """

    def set_law_state(self, memory: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> None:
        """Take a Python law's memory (OuterLoop.state)."""

class QPSettings:
    def __init__(self) -> None: ...

    @property
    def tau_min(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @tau_min.setter
    def tau_min(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def tau_max(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @tau_max.setter
    def tau_max(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def rate_step(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @rate_step.setter
    def rate_step(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def weights(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @weights.setter
    def weights(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], /) -> None: ...

    @property
    def p(self) -> int: ...

    @p.setter
    def p(self, arg: int, /) -> None: ...

    @property
    def redundant(self) -> bool: ...

    @redundant.setter
    def redundant(self, arg: bool, /) -> None: ...

    @property
    def warm_start(self) -> bool: ...

    @warm_start.setter
    def warm_start(self, arg: bool, /) -> None: ...

    @property
    def tolerance(self) -> float: ...

    @tolerance.setter
    def tolerance(self, arg: float, /) -> None: ...

    @property
    def infeasibility(self) -> float: ...

    @infeasibility.setter
    def infeasibility(self, arg: float, /) -> None: ...

    @property
    def max_iterations(self) -> int: ...

    @max_iterations.setter
    def max_iterations(self, arg: int, /) -> None: ...

    @property
    def max_inner_iterations(self) -> int: ...

    @max_inner_iterations.setter
    def max_inner_iterations(self, arg: int, /) -> None: ...

    @property
    def retry_iterations(self) -> int: ...

    @retry_iterations.setter
    def retry_iterations(self, arg: int, /) -> None: ...

    @property
    def active_tolerance(self) -> float: ...

    @active_tolerance.setter
    def active_tolerance(self, arg: float, /) -> None: ...

class TorqueQP:
    def __init__(self, settings: QPSettings) -> None:
        """
        The torque-limited QP's stages (mobman_pin/control/torque_qp.py), from its settings.
        """

    def reset(self) -> None:
        """Forget the previous solutions: the next solve starts cold."""

    def within(self, tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_previous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> bool:
        """Whether tau (k,) lies within the sample's box."""

    def solve(self, M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], C: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], d_hat: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Phi: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], phidot_eta: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], zeta: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], posture: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_previous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> tuple:
        """(tau, etadot, active, deficit, iterations, solved) of one sample."""

    def time_solves(self, inputs: Sequence[tuple[Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]]]) -> tuple:
        """
        (seconds, proxsuite's iterations) of solving each tuple of solve's arguments in turn, timed in C++.
        """

    @property
    def k(self) -> int: ...

SERIES: tuple = ...

SOURCE_DIGEST: str = ...

RUNNING: int = 0

COMPLETED: int = 1

DIVERGED: int = 2

BAD_TORQUE: int = 3

SINGULAR: int = 4
