"""The solver runs its fine count only while the arm touches something (physics.free_solver_iterations)."""

import pybullet as p

from binpick.config import PhysicsConfig
from binpick.sim.world import World


def _iterations(world: World) -> int:
    return world.client.getPhysicsEngineParameters()["numSolverIterations"]


def _falling_box(world: World) -> int:
    c = world.client
    shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.02, 0.02])
    return c.createMultiBody(0.1, shape, basePosition=[0, 0, 0.03])  # 4 cm above the floor at z = -0.03


def test_the_fine_count_runs_from_the_first_touch_to_the_last():
    world = World(PhysicsConfig(solver_iterations=150, free_solver_iterations=40))
    box = _falling_box(world)
    assert _iterations(world) == 150  # the fine count until the rule runs (a pile forms at it)
    world.refine_while_touching(box)
    world.step(5)
    assert _iterations(world) == 40  # nothing touched yet
    world.step(120)  # it lands on the floor and rests there
    assert world.client.getContactPoints(bodyA=box)
    assert _iterations(world) == 150
    world.client.resetBasePositionAndOrientation(box, [0, 0, 0.5], [0, 0, 0, 1])
    world.step(2)  # in the air again: the last step's contacts are gone
    assert _iterations(world) == 40
    world.close()


def test_null_keeps_the_fine_count_throughout():
    world = World(PhysicsConfig(solver_iterations=150, free_solver_iterations=None))
    world.refine_while_touching(_falling_box(world))
    for _ in range(3):
        world.step(60)
        assert _iterations(world) == 150
    world.close()


def _box_at(world: World, z: float, mass: float = 0.1) -> int:
    c = world.client
    shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.02, 0.02])
    return c.createMultiBody(mass, shape, basePosition=[0, 0, z])


def test_a_part_held_clear_is_solved_coarsely_and_one_pressed_on_another_finely():
    world = World(PhysicsConfig(solver_iterations=150, free_solver_iterations=40))
    hand = _box_at(world, 0.5, mass=0.0)  # a fixed "hand" in the air
    world.refine_while_touching(hand)
    _box_at(world, 0.545)  # a part resting on it, touching nothing else
    world.step(60)
    assert world.client.getContactPoints(bodyA=hand)
    assert _iterations(world) == 40
    _box_at(world, 0.59)  # a second part lands on the first: the hand now presses the first against it
    world.step(60)
    assert _iterations(world) == 150
    world.close()


def test_a_press_count_of_its_own_applies_once_the_rule_runs_and_the_pile_forms_at_the_fine_one():
    world = World(PhysicsConfig(solver_iterations=150, free_solver_iterations=40, press_solver_iterations=75))
    box = _falling_box(world)
    assert _iterations(world) == 150  # the pile forms at the fine count
    world.refine_while_touching(box)
    world.step(5)
    assert _iterations(world) == 40
    world.step(120)
    assert world.client.getContactPoints(bodyA=box) and _iterations(world) == 75
