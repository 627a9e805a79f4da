"""_jit.borrow: a compiled view without a reference count shares the data, shape and strides of its array."""

import numpy as np
from numba import njit

from spacerobot._jit import borrow, python_twin


@njit(cache=False)
def _fill_through(a, b):
    va = borrow(a)
    vb = borrow(b)
    for i in range(va.shape[0]):
        for j in range(va.shape[1]):
            va[i, j] = 10.0 * i + j
    vb[1] = va.sum()
    return va.shape[0], va.shape[1], va.strides[0]


def _python_user(a):
    v = borrow(a)
    v[0] = 7.0
    return v


def test_borrowed_view_writes_through_and_keeps_the_layout():
    a = np.zeros((3, 4))
    b = np.zeros(2)
    shape0, shape1, stride0 = _fill_through(a, b)
    assert (shape0, shape1, stride0) == (3, 4, 32)
    assert np.array_equal(a, 10.0 * np.arange(3)[:, None] + np.arange(4)[None, :])
    assert b[1] == a.sum() and b[0] == 0.0


def test_borrow_is_the_identity_in_the_interpreted_twin():
    f = python_twin(njit(cache=False)(_python_user))
    a = np.zeros(2)
    assert f(a) is a and a[0] == 7.0
