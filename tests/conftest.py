"""Tests run the kernels as plain Python (no numba compilation per circuit) unless a test asks
for the JIT; results are identical by construction (one source, two execution modes)."""
import os

os.environ.setdefault("MECHANET_JIT", "0")

# A fresh kernel cache per test session: a test must never pass on a module that an older
# version of the generator left on disk.
if "MECHANET_CACHE" not in os.environ:
    import tempfile

    os.environ["MECHANET_CACHE"] = tempfile.mkdtemp(prefix="mechanet-test-cache-")
