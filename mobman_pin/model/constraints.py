"""Rolling constraints of a differential drive and their null space (eqs. 2-3).

Velocities are Pinocchio's: the planar root joint at the base frame B carries
the body-frame twist (v_x, v_y, omega) of B, followed by the joint rates. In
these coordinates the constraint matrix A and its null-space basis S are
constant, so Sdot = 0 and the reduced Coriolis term is simply S^T C.

For the paper's robot (wheels at y = -b and +b on an axle through B's origin)
the three constraints are (docs/design.md, section 3):

    v_y = 0                       (no lateral slip at P0)
    v_x + b omega = r dth_r       (right wheel rolls)
    v_x - b omega = r dth_l       (left wheel rolls)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import WheelGeometryError

#: Tolerance on the geometric tests of a differential drive [m] or [-].
GEOMETRY_TOLERANCE: float = 1e-6


@dataclass(frozen=True)
class WheelGeometry:
    """Geometry of a differential drive in the base frame B (x forward, y left).

    Attributes:
        radius: Wheel radius r in [m].
        axle_x: x of the common wheel axle in B in [m] (0 when B is on it).
        right_y: y of the right wheel centre in B in [m] (-b for the paper robot).
        left_y: y of the left wheel centre in B in [m] (+b).
        right_sign: +1 if a positive right wheel rate rolls the platform forward.
        left_sign: +1 if a positive left wheel rate rolls the platform forward.
    """

    radius: float
    axle_x: float
    right_y: float
    left_y: float
    right_sign: float = 1.0
    left_sign: float = 1.0

    def __post_init__(self):
        if not (np.isfinite(self.radius) and self.radius > 0.0):
            raise WheelGeometryError(f"wheel radius must be positive, got {self.radius} m")
        if not self.left_y - self.right_y > GEOMETRY_TOLERANCE:
            raise WheelGeometryError(
                f"the left wheel (y = {self.left_y} m) must be to the left of the right "
                f"wheel (y = {self.right_y} m) in the base frame"
            )

    @property
    def half_track(self) -> float:
        """Half the distance between the wheel centres, b in [m]."""
        return 0.5 * (self.left_y - self.right_y)

    def base_twist_matrix(self) -> np.ndarray:
        """The 3x2 matrix from wheel rates (dth_r, dth_l) [rad/s] to the body
        twist (v_x [m/s], v_y [m/s], omega [rad/s]) of B.

        Solves the two rolling constraints v_x - omega y_i = r s_i dth_i and the
        no-slip constraint v_y + omega axle_x = 0.
        """
        r, width = self.radius, self.left_y - self.right_y
        omega = np.array([r * self.right_sign, -r * self.left_sign]) / width
        v_x = np.array([r * self.right_sign, 0.0]) + self.right_y * omega
        v_y = -self.axle_x * omega
        return np.vstack([v_x, v_y, omega])

    def constraint_rows(self) -> np.ndarray:
        """The 3x5 constraint matrix on (v_x, v_y, omega, dth_r, dth_l), eq. 2."""
        r = self.radius
        return np.array(
            [
                [0.0, 1.0, self.axle_x, 0.0, 0.0],
                [1.0, 0.0, -self.right_y, -r * self.right_sign, 0.0],
                [1.0, 0.0, -self.left_y, 0.0, -r * self.left_sign],
            ]
        )


def wheel_geometry_from_axes(
    radius: float,
    right_centre: np.ndarray,
    right_axis: np.ndarray,
    left_centre: np.ndarray,
    left_axis: np.ndarray,
) -> WheelGeometry:
    """Build and check a differential drive from the wheel joints in B.

    Args:
        radius: Wheel radius in [m].
        right_centre, left_centre: Wheel centres in B, 3-vectors in [m].
        right_axis, left_axis: Unit joint axes in B.

    Raises:
        WheelGeometryError: An axis is not horizontal or not along B's y, or
            the two wheels are not on one axle.
    """
    tol = GEOMETRY_TOLERANCE
    signs = []
    for side, axis in (("right", right_axis), ("left", left_axis)):
        axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        if abs(axis[0]) > tol or abs(axis[2]) > tol:
            raise WheelGeometryError(
                f"the {side} wheel axis in the base frame is {np.round(axis, 6)}; a "
                "differential drive needs both axes along the base y axis"
            )
        signs.append(float(np.sign(axis[1])))
    dx = float(right_centre[0] - left_centre[0])
    if abs(dx) > tol:
        raise WheelGeometryError(
            f"the wheels are not on one axle: right wheel centre at x = {right_centre[0]:.6g} m, "
            f"left at x = {left_centre[0]:.6g} m in the base frame"
        )
    return WheelGeometry(
        radius=float(radius),
        axle_x=float(0.5 * (right_centre[0] + left_centre[0])),
        right_y=float(right_centre[1]),
        left_y=float(left_centre[1]),
        right_sign=signs[0],
        left_sign=signs[1],
    )
