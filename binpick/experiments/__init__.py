"""Experiments: one episode (runner), sweeps (with a Ray backend), the bench suite, reports, the report schema and
output folders."""
