"""The dense trial operator of an identified plant with a lead of several samples."""

from __future__ import annotations

import numpy as np
import pytest

from ilc_cosim.analysis.dense import dense_trial_operator


@pytest.mark.parametrize("lead", [1, 3, 7])
def test_lead_learns_from_the_error_lead_samples_ahead(lead: int) -> None:
    """u_k learns from z at sample min(k + lead, N) (the tail repeats the last sample):
    T = I - L with block (k, c) of L = K_s G_{s-1, c}, written out by loops."""
    rng = np.random.default_rng(1)
    n, nu, nz = 6, 2, 3
    g = rng.normal(size=(n * nz, n * nu))
    gains = rng.normal(size=(n + 1, nu, nz))
    expect = np.eye(n * nu)
    for k in range(n):
        s = min(k + lead, n)
        expect[k * nu:(k + 1) * nu] -= gains[s] @ g[(s - 1) * nz:s * nz]
    t = dense_trial_operator(g, gains, current=False, previous=True, lead=lead)
    np.testing.assert_allclose(t, expect, rtol=0, atol=1e-12)  # a few products of O(1) terms


def test_negative_lead_is_refused() -> None:
    from ilc_cosim.exceptions import ConfigError

    with pytest.raises(ConfigError, match="lead expected an integer >= 0"):
        dense_trial_operator(np.zeros((6, 6)), np.zeros((7, 1, 1)), current=False,
                             previous=True, lead=-1)
