"""One plant protocol behind one simulate(): the rolling plant given as a robot
or as a RollingPlant is the same run, a plant registered by a user runs with
the same signature, and what is no plant is refused by name."""

import dataclasses

import numpy as np
import pytest

import mobman_pin as mp
from mobman_pin.model import paper
from mobman_pin.sim.plant import plant_loop
from mobman_pin.sim.rolling import simulate_rolling


@pytest.fixture(scope="module")
def start(robot):
    q0 = robot.configuration(*paper.INITIAL_BASE, [*paper.INITIAL_WHEELS, *paper.INITIAL_ARM])
    controller = mp.DecouplingController(robot, mp.Circle(), theta_start=list(paper.INITIAL_ARM))
    return q0, np.zeros(robot.k), controller


def test_a_robot_is_the_rolling_plant(robot, start):
    q0, eta0, controller = start
    friction = mp.Friction(viscous=(0.01, 0.01, 0.02, 0.02))
    bare = mp.simulate(robot, q0, eta0, 0.2, controller, friction=friction, backend="python")
    wrapped = mp.simulate(mp.RollingPlant(robot, friction), q0, eta0, 0.2, controller, backend="python")
    assert np.array_equal(bare.q, wrapped.q) and np.array_equal(bare.tau, wrapped.tau)
    assert wrapped.backend == "python"


def test_a_registered_plant_runs_with_the_same_signature(robot, start):
    """Adding a plant: a class with robot and kind, a loop, one register_plant call."""
    q0, eta0, controller = start
    calls = []

    @dataclasses.dataclass(frozen=True)
    class Recording:
        robot: object
        kind: str = "recording"

    def loop(plant, q0_, eta0_, duration, policy, settings):
        calls.append(settings)
        return simulate_rolling(plant.robot, q0_, eta0_, duration, policy, **vars(settings))

    mp.register_plant(Recording, loop)
    result = mp.simulate(Recording(robot), q0, eta0, 0.1, controller, dt_control=2e-3, backend="python")
    assert plant_loop(Recording(robot)) is loop
    assert calls[0].dt_control == 2e-3 and calls[0].backend == "python"
    reference = mp.simulate(robot, q0, eta0, 0.1, controller, dt_control=2e-3, backend="python")
    assert np.array_equal(result.q, reference.q)


def test_what_is_no_plant_is_refused_by_name(robot, start):
    q0, eta0, controller = start
    with pytest.raises(mp.ParameterError, match=r"plant = 'str': is no plant.*RollingPlant"):
        mp.simulate("robot", q0, eta0, 0.1, controller)
    with pytest.raises(mp.ParameterError, match=r"friction = .*carries its own joint friction"):
        mp.simulate(mp.RollingPlant(robot), q0, eta0, 0.1, controller, friction=mp.Friction(viscous=0.1))
