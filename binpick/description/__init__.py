"""The physical cell as plain data, the one owner of each fact: its hardware (physics, totes, camera, gripper,
arm), the hand, the tote shape, the materials and the scene; the packaged assets beside it (robots/, objects/,
configs/). Imports only binpick.core."""
