"""Benchmarks: speed against LIGGGHTS (against_liggghts) and the two engines on the same physics
(engine_equivalence). Run from the project root as modules: python3 -m benchmarks.<name>."""
