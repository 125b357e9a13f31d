"""Images to grasps. Proposers register themselves by name."""

from binpick.perception.grasp import PROPOSERS, Grasp, PerceptionRequest, make_proposer

__all__ = ["PROPOSERS", "Grasp", "PerceptionRequest", "make_proposer"]
