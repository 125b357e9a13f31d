"""Parts outside both totes: each is reported with why it left, from what the cell was doing then."""

from types import SimpleNamespace

import numpy as np
import pybullet
import pytest

from binpick.cell import Cell
from binpick.cell.referee.drops import DROP_CAUSES, by_cause
from binpick.config import load_config


@pytest.fixture
def cell():
    c = Cell(load_config(overrides=["seed=402", "scene.objects=3", "perception.proposer=analytic"]), proposer=None)
    yield c
    c.close()


def _throw(cell, obj, to) -> None:
    """Test set-up only: put a part in flight at `to` and let it land."""
    c = cell.wc.world.client
    c.resetBasePositionAndOrientation(obj.body, list(to), [0, 0, 0, 1])
    c.changeDynamics(obj.body, -1, activationState=pybullet.ACTIVATION_STATE_WAKE_UP)
    cell.clock.step(int(1.0 / cell.clock.dt))


def test_a_part_that_leaves_the_source_during_the_approach_was_pushed_out(cell):
    part = cell.wc.objects[0]
    cell.forensics.aim(None, SimpleNamespace(position=np.zeros(3)))  # the hand sets off
    _throw(cell, part, cell.wc.source.center + [0.0, -0.4, 0.1])
    drops = cell.drops.report()
    assert [d["name"] for d in drops] == [part.name]
    assert drops[0]["cause"] == "pushed out by the approach" and drops[0]["at_s"] is not None
    assert by_cause(drops) == {"pushed out by the approach": 1}


def test_a_part_that_leaves_the_destination_after_its_release_bounced_out(cell):
    part, other = cell.wc.objects[0], cell.wc.objects[1]
    dest = cell.wc.destination
    _throw(cell, part, dest.center + [0.0, 0.0, 0.05])
    _throw(cell, other, dest.center + [0.05, 0.0, 0.05])
    cell.forensics.released = part.body
    outside = dest.center + [0.0, 0.4, 0.1]
    _throw(cell, part, outside)
    _throw(cell, other, outside + [0.1, 0.0, 0.0])
    causes = {d["name"]: d["cause"] for d in cell.drops.report()}
    assert causes == {part.name: "bounced out at release", other.name: "knocked out of the destination"}


def test_a_part_that_comes_back_into_a_tote_is_not_dropped(cell):
    part = cell.wc.objects[0]
    _throw(cell, part, cell.wc.source.center + [0.0, -0.4, 0.1])
    _throw(cell, part, cell.wc.source.center + [0.0, 0.0, 0.2])
    assert cell.drops.report() == [] and cell.referee.accounting()["dropped"] == 0
    assert set(by_cause([{"cause": c} for c in DROP_CAUSES])) == set(DROP_CAUSES)
    assert np.isfinite(cell.clock.now_s)


def test_a_part_heaped_high_above_the_destination_is_reported_so(cell):
    part = cell.wc.objects[0]
    c = cell.wc.world.client
    c.changeDynamics(part.body, -1, mass=0.0)  # test set-up only: the part stays where it is put
    c.resetBasePositionAndOrientation(part.body, list(cell.wc.destination.center + [0.0, 0.0, 0.3]), [0, 0, 0, 1])
    cell.clock.step(24)
    assert [d["cause"] for d in cell.drops.report()] == ["heaped above the destination's rim"]


def test_a_part_that_leaves_during_a_recovery_drag_is_blamed_on_the_drag(cell):
    part = cell.wc.objects[0]
    with cell.ladder.record("drag", "no_grasp", ""):
        _throw(cell, part, cell.wc.source.center + [0.0, -0.4, 0.1])
    assert by_cause(cell.drops.report()) == {"moved out by the recovery's drag": 1}


def test_a_source_part_that_leaves_during_the_transfer_rode_out_with_the_target(cell):
    part = cell.wc.objects[1]
    f = cell.forensics
    f.aim(None, SimpleNamespace(position=np.zeros(3)))
    f.stage = "transfer"  # the hand carries another part toward the destination
    _throw(cell, part, cell.wc.source.center + [0.0, -0.4, 0.3])
    f.stage = None
    assert [d["cause"] for d in cell.drops.report()] == ["carried out with the target"]


def test_a_part_that_flies_on_over_the_destination_keeps_where_it_left_from(cell, monkeypatch):
    part = cell.wc.objects[1]
    f = cell.forensics
    f.aim(None, SimpleNamespace(position=np.zeros(3)))
    f.stage = "transfer"  # it rode on the held part, and flies on when the arm brakes over the destination
    dest = cell.wc.destination
    with monkeypatch.context() as m:
        m.setattr(cell.wc.world, "body_speed", lambda body: 2.0)  # test set-up only: seen in flight
        _throw(cell, part, dest.center + [0.0, 0.0, 0.3])
    _throw(cell, part, dest.center + [0.0, 0.4, 0.1])
    f.stage = None
    assert [d["cause"] for d in cell.drops.report()] == ["carried out with the target"]
