"""The recovery ladder: what the cell does when a look finds nothing it can pick, rung by rung.

1. fallback: the fallback proposers on the same image (no motion; their compute on the clock);
2. tilted: grasps whose approach leans away from the vertical, on the same image, for parts against walls
   and in corners where a level palm meets the wall below the rim;
3. drag: press the closed fingertips on a part at a wall or in a corner and slide it off, then look again;
4. closer_look: look again from `close_height_m` above each quarter of the tote, where the objects are
   larger in the image, and plan from that view;
5. disturb: push the top of the pile (from the depth image) with the closed fingers toward the tote's
   centre, then look again; each pass without a delivered pick pushes somewhere else.

Every rung is executed physically and charged to the cell clock, and decides only from images, joint
states and the gripper. The cell is stuck when `max_passes` passes in a row deliver nothing, or when no
rung is left to try (nothing found, and nowhere left to push).
"""

from binpick.cell.recovery.ladder import Ladder, RecoveryConfig
from binpick.cell.recovery.rung import LOOK_AGAIN, RUNGS, STUCK, Rung, register_rung

__all__ = ["LOOK_AGAIN", "RUNGS", "STUCK", "Ladder", "RecoveryConfig", "Rung", "register_rung"]
