"""Shared basics: geometry, the one error type, paths, the strict config base and the wire format.

Imports nothing of binpick."""
