"""MuJoCo as an independent plant with contacts and slip: the model built from the
URDF (:mod:`.model`), the plant (:mod:`.plant`) and the loop on it
(:mod:`.loop`). Needs ``mujoco`` (``pip install 'mobman_pin[mujoco]'``);
importing the package does not.
"""

from ..sim.plant import register_plant
from .loop import mujoco_loop
from .plant import MujocoPlant

register_plant(MujocoPlant, mujoco_loop)
