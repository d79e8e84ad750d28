"""Tests run the kernels as plain Python (no numba compilation per circuit) unless a test asks
for the JIT; results are identical by construction (one source, two execution modes)."""
import os

os.environ.setdefault("MECHANET_JIT", "0")
