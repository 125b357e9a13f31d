"""Observers of the cell. The cell works the same with the NullRecorder; rerun is imported lazily."""

from __future__ import annotations


class NullRecorder:
    """Records nothing."""

    path = None

    def setup(self, cell) -> None:
        pass

    def log_state(self, cell) -> None:
        pass

    def log_perception(self, cell, frame, grasps, chosen) -> None:
        pass

    def log_pick(self, cell, event) -> None:
        pass

    def close(self) -> None:
        pass
