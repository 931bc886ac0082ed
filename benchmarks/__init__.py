"""Benchmarks: each writes machine-readable JSON (make bench)."""
