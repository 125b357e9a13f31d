"""Shared basics: geometry, the one error type, paths, the strict config base, the intervals, the wire format,
and the workers (processes, Ray) that sweeps and datasets run on.

Imports nothing of binpick."""
