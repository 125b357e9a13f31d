"""The pick cycle, in rooms: the clock, the executor, the planner, the looks, one pick, the episode.

The one package that joins sim, perception and planning.
"""

from binpick.cell.episode import Cell, stop_rule
from binpick.cell.planner import Plan
from binpick.cell.sensing import perception_request

__all__ = ["Cell", "Plan", "perception_request", "stop_rule"]
