"""pybullet only: world, robot, camera, objects. Knows nothing of learning or planning."""

from binpick.core.quiet import quiet_stdout

with quiet_stdout():  # pybullet prints its build time from C on first import
    import pybullet  # noqa: F401
