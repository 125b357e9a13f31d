"""binpick: a PyBullet bin-picking cell that measures picks per hour."""

__version__ = "0.1.0"
