"""The Franka Hand's geometry, defined once. The labeller, both proposers, the depth-profile checks and
the recording take their dimensions from here.

Sizes are the hand's, relative to the TCP (the point between the fingertip pads), with a small margin.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from binpick.description.hardware import GripperConfig


@dataclass(frozen=True)
class HandGeometry:
    max_width_m: float = 0.08  # the stroke; from robot.gripper.max_width_m
    finger_thick_m: float = 0.012  # a pad's depth along the opening direction
    finger_width_m: float = 0.022  # a pad's width across it
    finger_below_tcp_m: float = 0.009  # the fingertips reach this far below the TCP
    palm_above_tcp_m: float = 0.039  # the palm's underside sits this far above the TCP
    palm_size_m: tuple[float, float] = (0.065, 0.205)  # palm footprint: across, along the opening direction
    column_m: float = 0.12  # free space above the palm for the descent
    open_margin_m: float = 0.01  # the fingers open this much wider than the grasp while the arm approaches
    # The wrist camera (robots/.../panda_binpick.urdf, camera_body) hangs off one side of the palm: its box
    # spans these distances across the fingers (on the hand's +x side), +-camera_half_along_m along them.
    camera_across_m: tuple[float, float] = (0.0475, 0.0725)
    camera_half_along_m: float = 0.0495
    camera_above_tcp_m: float = 0.0835
    body_tall_m: float = 0.092  # palm underside to the top of the hand's body, 2.6 cm past the flange (hand.obj)
    wrist_half_m: float = 0.045  # the wrist link's half width, just above the flange
    # Grasp centre below the local top surface, tried deep first where the palm allows.
    grasp_depths_m: tuple[float, ...] = (0.02, 0.01)
    min_depth_m: float = 0.006  # the pads must overlap at least this much of the object

    @classmethod
    def of(cls, gripper: GripperConfig) -> HandGeometry:
        """The hand as configured: its stroke, and long fingertips carry the TCP further from the palm."""
        extra = gripper.extension_m
        return cls(
            max_width_m=gripper.max_width_m,
            palm_above_tcp_m=cls.palm_above_tcp_m + extra,
            camera_above_tcp_m=cls.camera_above_tcp_m + extra,
        )

    @property
    def finger_length_m(self) -> float:
        return self.finger_below_tcp_m + self.palm_above_tcp_m


FRANKA_HAND = HandGeometry()
OPEN_MARGINS_M = (0.016, 0.03, 0.045)  # how far past the object a labelled grasp opens, narrowest first
