"""Benchmark support: random worlds and the exact optimum they are measured against."""
