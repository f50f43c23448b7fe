"""Benchmarks, run by `gcs bench ...`; figures go to docs/benchmarks.md."""
