"""The counter-based generator timed by ``benchmarks/noise_generators.py`` is the real one.

Its Philox4x64-10 words must equal numpy's :class:`numpy.random.Philox` bit for bit (source:
numpy's own implementation of Salmon et al. 2011), else the benchmark's comparison with the
envs' PCG64 streams (docs/performance.md) would time something else.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "noise_generators.py"


@pytest.fixture(scope="module")
def bench():
    # imported as a real module (in sys.modules): numba's on-disk cache of its cache=True
    # kernels rebuilds their environment by importing the module, which fails for a module
    # known to no one (the second run of the suite then raised ModuleNotFoundError)
    spec = importlib.util.spec_from_file_location("noise_generators", PATH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop(spec.name, None)


def test_philox_words_equal_numpy(bench):
    bench.check_against_numpy(n_keys=4, n_steps=16)


def test_philox_words_differ_from_a_wrong_counter(bench):
    """The check can fail: counter t instead of numpy's t + 1 gives other words."""
    keys = np.array([[1, 2]], dtype=np.uint64)
    out = np.empty((1, 4), dtype=np.uint64)
    bench.philox_raw(keys, 0, out)
    ref = np.random.Philox(key=keys[0]).random_raw(4)
    assert not np.array_equal(out[0], ref)
    bench.philox_raw(keys, 1, out)
    np.testing.assert_array_equal(out[0], ref)
