"""The innovation figures' rejected events: (K, d) for every K, none rejected included (a run
whose gate rejected no NHC event crashed figure 77 with 'cannot reshape array of size 0')."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.plot.figures_kf import rejected_innovations
from navlab.sensors import registry


class _Store:
    def __init__(self, arrays):
        self.arrays = arrays

    def est_has(self, name):
        return name in self.arrays

    def est_get(self, name):
        return self.arrays[name]


@pytest.mark.parametrize("sensor", ["NHC", "posm", "DVL", "depthm"])
@pytest.mark.parametrize("k", [0, 1, 3])
def test_rejected_innovations_shape(sensor, k):
    d = registry.get(sensor).dim
    stored = np.zeros((k, d)) if k else np.zeros((0,))   # an empty history is saved 1-D
    t, nu = rejected_innovations(_Store({f"sav_innov_rejected_{sensor}": stored,
                                         f"{sensor}_innov_rejected_tv": np.arange(k, dtype=float)}),
                                 sensor)
    assert t.shape == (k,) and nu.shape == (k, d)


def test_no_gate_no_rejected():
    assert rejected_innovations(_Store({}), "NHC") is None
