"""The judge: a released part is judged once it rests, the cell's clock never waits for it, and picks are
tallied in the order they ended."""

from types import SimpleNamespace

from binpick.cell.referee.judge import Judge
from binpick.observe.metrics import PickEvent


class FakeCell:
    """The judge's view of a cell: a clock, one part's speed and place, and a tally."""

    def __init__(self):
        self.clock = SimpleNamespace(now_s=0.0, dt=0.01, step=self._step)
        self.speed = {7: 0.5}  # body 7 is still bouncing
        self.inside = {7: True}
        self.wc = SimpleNamespace(
            world=SimpleNamespace(body_speed=lambda b: self.speed[b]), delivered=lambda b: self.inside[b]
        )
        self.cfg = SimpleNamespace(episode=SimpleNamespace(rest_timeout_s=1.5))
        self.tallied = []

    def _step(self, n=1):
        self.clock.now_s += n * self.clock.dt
        self.speed[7] = max(0.0, self.speed[7] - 0.05 * n)

    def tally(self, ev):
        self.tallied.append(ev)


def pick(index, outcome="failure", reason="no_grasp"):
    return PickEvent(index, outcome, reason, 0.0, 1.0, grasp={"position_m": [0, 0, 0]})


def test_a_released_part_is_judged_once_it_rests_and_later_picks_wait_their_turn():
    cell = FakeCell()
    judge = Judge(cell.clock, cell.wc.world, cell.wc.delivered, cell.tally, 1.5)
    released, empty = pick(0), pick(1, reason="empty_grasp")
    judge.later(released, 7, held_at_release=True)
    judge.done(empty)
    assert cell.tallied == [] and judge.pending_s == 2.0  # both spent, neither counted yet
    cell.clock.now_s = 0.5
    judge.ready()
    assert cell.tallied == []  # still moving, and within the rest timeout: nothing is judged
    cell.speed[7] = 0.0
    judge.ready()
    assert cell.tallied == [released, empty]  # in the order they ended
    assert released.outcome == "success" and released.reason is None


def test_a_part_that_rests_outside_the_destination_was_missed_and_settle_lets_it_rest():
    cell = FakeCell()
    cell.inside[7] = False
    judge = Judge(cell.clock, cell.wc.world, cell.wc.delivered, cell.tally, 1.5)
    ev = pick(0)
    judge.later(ev, 7, held_at_release=True)
    judge.settle()  # the episode is over: physics runs, billed to no pick, until the part rests
    assert cell.speed[7] == 0.0 and cell.clock.now_s < 1.5
    assert cell.tallied == [ev] and ev.reason == "missed_destination"


def test_a_part_still_moving_after_the_rest_timeout_is_judged_where_it_is():
    cell = FakeCell()
    judge = Judge(cell.clock, cell.wc.world, cell.wc.delivered, cell.tally, 1.5)
    ev = pick(0)
    judge.later(ev, 7, held_at_release=False)
    cell.inside[7] = False
    cell.clock.now_s = 2.0
    judge.ready()
    assert cell.tallied == [ev] and ev.reason == "slipped"
