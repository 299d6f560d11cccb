"""Benchmarks: one script per claim, `python -m benchmarks.NAME`."""
