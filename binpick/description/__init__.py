"""The cell described as plain data: its hardware (physics, totes, camera, gripper, arm), the hand, the tote shape,
the motion and the scene. Imports only binpick.core."""
