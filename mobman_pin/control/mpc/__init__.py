"""Model-predictive control on the reduced nonholonomic dynamics, with crocoddyl and mim-solvers.

One module per job: :mod:`~mobman_pin.control.mpc.settings` (the scenario's
``[controller.mpc]`` record; no solver needed), :mod:`~mobman_pin.control.mpc.state`
(x = (q, eta) as crocoddyl's state), :mod:`~mobman_pin.control.mpc.costs`,
:mod:`~mobman_pin.control.mpc.ground` (traction and tip constraints),
:mod:`~mobman_pin.control.mpc.action` (one node: Euler step, costs,
constraints), :mod:`~mobman_pin.control.mpc.problem` (the horizon and its
solver) and :mod:`~mobman_pin.control.mpc.controller` (the receding-horizon
policy). Only ``settings`` is imported here: the others need the ``[mpc]``
extra (``pip install 'mobman_pin[mpc]'``). docs/design.md, section 22.
"""

from .settings import BETWEEN_UPDATES, MPC_ALLOCATION, MPC_EXTRA, MPCSettings, require_solvers

__all__ = ["BETWEEN_UPDATES", "MPC_ALLOCATION", "MPC_EXTRA", "MPCSettings", "require_solvers"]
