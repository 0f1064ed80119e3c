"""The robot: a URDF read safely (:mod:`.urdf_io`), Pinocchio's model with the
rolling constraints and their null space (:mod:`.constraints`, :mod:`.robot`:
the reduced dynamics of eqs. 4-5), where the robot is (:mod:`.kinematics`),
integration on the configuration manifold (:mod:`.integrators`), a plant that
differs from the model (:mod:`.uncertainty`) and the paper's setting
(:mod:`.paper`).
"""
