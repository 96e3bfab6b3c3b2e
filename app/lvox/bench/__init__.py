"""Benchmarks: speed against accuracy, and agreement with external peers (``lvox bench``)."""
