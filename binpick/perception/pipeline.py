"""A proposer's answer made ready for the cell: any proposer's grasps (a plugin's too) pre-shaped, screened by
the shared checks, re-ranked by the quality net where configured, weighed by the cell's preferences, ranked."""

from __future__ import annotations

from binpick.perception.along_walls import along_walls
from binpick.perception.checks import screen
from binpick.perception.grasp import PerceptionRequest, Proposal, as_proposal, rank
from binpick.perception.preference import preferred
from binpick.perception.preshape import preshape


def propose(req: PerceptionRequest, proposer, perception, checks) -> Proposal:
    """`perception` is the config's perception section, `checks` its checks section."""
    result = as_proposal(proposer(req), req.max_width_m, req.max_grasps)
    grasps = result.grasps + along_walls(req, result.grasps) if checks.along_walls else result.grasps
    grasps = preshape(req, grasps) if checks.preshape else grasps
    grasps, _ = screen(req, grasps, checks)
    if perception.rerank == "quality":
        from binpick.perception.quality import rerank

        grasps = rerank(req.frame, rank(grasps)[: perception.quality_top], perception.quality_min,
                        perception.quality_weights)  # fmt: skip
    grasps = preferred(req, grasps, perception.centre_weight, perception.width_weight)
    return Proposal(rank(grasps), result.maps)


def screened(req: PerceptionRequest, grasps, checks) -> list:
    """Grasps from elsewhere (the labeller's, in trials) through the same checks, ranked."""
    kept, _ = screen(req, grasps, checks)
    return rank(kept)
