"""Environments for outside learners: the Gymnasium environment binpick/BinPick-v0."""
