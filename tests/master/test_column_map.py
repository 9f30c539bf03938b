"""The compiled column map of a law's between-trial increment (``ColumnMap``) against
the CasADi virtual machine it replaces: the same numbers bit for bit, for fixed and
self-learning gains, on (N, n) arrays passed as their transposes."""

from __future__ import annotations

import numpy as np
import pytest

from ilc_cosim.learning import FixedGains, LearningLaw, SelfLearningGains
from ilc_cosim.master.compiled import ColumnMap

LAWS = [
    LearningLaw("fixed", FixedGains(kp=[500.0, 200.0, 0.0], kd=[250.0, 0.0, 15.0]),
                mode="previous", lead=1),
    LearningLaw("sl", SelfLearningGains(a_p=[500.0, 200.0, 50.0], b_p=[500.0, 200.0, 50.0],
                                        c_p=10.0, a_d=[187.5, 60.0, 11.25],
                                        b_d=[125.0, 40.0, 7.5], c_d=1.0, d_d=10.0),
                mode="previous", lead=1),
]


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_compiled_map_equals_the_casadi_vm_bit_for_bit(law: LearningLaw) -> None:
    n, n_samples = 3, 257
    rng = np.random.default_rng(4)
    e = 0.3 * rng.standard_normal((n_samples, n))
    de = rng.standard_normal((n_samples, n))
    fun = law.increment_function(n, n_samples)
    fmap = ColumnMap(fun)
    assert fmap.compiled  # a C compiler is there: the compiled path is what is tested
    got = fmap(e.T, de.T)
    assert got.shape == (n, n_samples)
    # the generated C does the VM's operations in its order (no FMA: -ffp-contract=off)
    np.testing.assert_array_equal(got, np.asarray(fun(e.T, de.T)))
    # and the law's update gives the same stored input with either
    u = rng.standard_normal((n_samples, n))
    np.testing.assert_array_equal(law.update(u, e, de, 0.01, fmap),
                                  law.update(u, e, de, 0.01, fun))


def test_without_compiling_it_is_the_casadi_function() -> None:
    fun = LAWS[0].increment_function(3, 10)
    fmap = ColumnMap(fun, compiled=False)
    e, de = np.ones((3, 10)), np.full((3, 10), 2.0)
    assert not fmap.compiled
    np.testing.assert_array_equal(np.asarray(fmap(e, de)), np.asarray(fun(e, de)))
    # by hand: kp e + kd de with e = 1, de = 2
    np.testing.assert_array_equal(np.asarray(fmap(e, de))[:, 0], [1000.0, 200.0, 30.0])


def test_a_wrong_shape_is_named() -> None:
    fmap = ColumnMap(LAWS[0].increment_function(3, 10))
    with pytest.raises(ValueError, match=r"input 1 must be 3 x 10, got \(10, 3\)"):
        fmap(np.ones((3, 10)), np.ones((10, 3)))
