"""The one door to the simulator's ground truth: the referee (truth), and its rooms: the judge of released parts,
the drops and the forensics of failed grasps. Data generation reaches the grasp labeller through here too."""

from binpick.cell.referee.truth import DETAILS, Referee, lift_failure
from binpick.sim.grasp_truth import GraspLabeller, contexts

__all__ = ["DETAILS", "GraspLabeller", "Referee", "contexts", "labeller", "lift_failure"]


def labeller(wc):
    """The ground-truth grasp labeller (sim.grasp_truth) for a workcell's hand: training labels only."""
    from binpick.description.hand import HandGeometry

    return GraspLabeller(wc.world.client, HandGeometry.of(wc.cfg.robot.gripper))
