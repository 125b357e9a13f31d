"""Observers: events, the metrics tally, the rerun recording, its blueprint and the live display. They watch the
cell through events and never steer it."""
