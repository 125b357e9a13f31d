"""What counts as in a tote: inside its walls at the part's height, with no margin (issue 37)."""

import math

import numpy as np
import pytest

from binpick.description.hardware import PhysicsConfig, ToteConfig
from binpick.sim.world import Tote, World

SLOPED = ToteConfig(center_m=(0.5, 0.0, 0.0), inner_size_m=(0.4, 0.3, 0.15), wall_slope_deg=15.0)


@pytest.mark.parametrize("z", [0.0, 0.05, 0.1, 0.15])
def test_inside_follows_the_leaning_wall(z):
    tote = Tote(-1, SLOPED)
    wall_x = 0.2 - (0.15 - z) * math.tan(math.radians(15.0))  # the inner face at this height
    assert tote.contains((0.5 + wall_x - 1e-4, 0.0, z))
    assert not tote.contains((0.5 + wall_x + 1e-4, 0.0, z))
    assert not tote.contains((0.5, -(0.15 - (0.15 - z) * math.tan(math.radians(15.0))) - 1e-4, z))


def test_on_the_rim_or_beside_the_tote_is_out():
    tote = Tote(-1, SLOPED)
    assert not tote.contains((0.5 + 0.205, 0.0, 0.155))  # on the wall's top, 1 cm thick
    assert not tote.contains((0.5 + 0.22, 0.0, 0.01))  # on the table beside it
    assert not tote.contains((0.5, 0.0, 0.2))  # above the rim: only with room for a pile
    assert tote.contains((0.5, 0.0, 0.2), above_rim_m=0.1)
    assert tote.contains((0.5 + 0.21, 0.0, 0.14), margin_m=0.03)  # the forensics' "near it" keeps a margin


def test_a_part_resting_on_a_leaning_wall_counts_as_inside():
    world = World(PhysicsConfig())
    try:
        tote = world.add_tote(SLOPED)
        c = world.client
        shape = c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.02, 0.02, 0.01])
        slope = math.radians(15.0)
        at = (0.5 + 0.2 - 0.08 * math.tan(slope) - 0.02, 0.0, 0.09)  # just inside the wall, part way up
        body = c.createMultiBody(0.1, shape, basePosition=at)
        world.step(int(1.5 / world.dt))
        pos = world.body_position(body)
        assert pos[2] < 0.05 or not np.isclose(pos[0], at[0], atol=1e-3)  # it moved: slid down the wall
        assert tote.contains(pos)
    finally:
        world.close()


def test_a_part_on_a_pile_that_tops_the_rim_is_in_its_tote():
    from binpick.cell.workcell import PILE_ABOVE_RIM_M

    tote = Tote(-1, SLOPED)
    assert not tote.contains((0.5, 0.0, 0.17))
    assert tote.contains((0.5, 0.0, 0.17), above_rim_m=PILE_ABOVE_RIM_M)
