"""Images to grasps. Each proposer registers its config in proposers.py's table from the module beside its code;
importing this package registers the built-in ones (their configs alone: no proposer code or torch loads)."""

from binpick.perception import analytic, plugin, remote, tilted  # noqa: F401  (registers them)
from binpick.perception.factory import build_proposer, make_proposer
from binpick.perception.grasp import Grasp, PerceptionRequest
from binpick.perception.graspvdn import config as _graspvdn_config  # noqa: F401
from binpick.perception.proposers import PROPOSERS

__all__ = ["PROPOSERS", "Grasp", "PerceptionRequest", "build_proposer", "make_proposer"]
