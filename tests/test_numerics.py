"""The estimators' shared numerics (maglev.numerics, native/controller/numerics.c).

- the ridged solver is numpy's solve of the ridged system, and equal to the bit to the loops
  it is unrolled from and to the C ``mgl_solve_ridged`` (n = 3, 4, 5: the coil, delay and
  interval regressions).
"""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

from maglev import numerics
from native_ctypes import library


def _loop_solve(S, q, ridge):
    """The elimination as the C writes it, in loops (the order ``ridged_solver`` unrolls)."""
    n = len(q)
    A, r = [], 0
    for i in range(n):
        A.append([0.0] * i + list(S[r:r + n - i]))
        A[i][i] += ridge
        r += n - i
    b = list(q)
    for k in range(n):
        for i in range(k + 1, n):
            l = A[k][i] / A[k][k]
            for j in range(i, n):
                A[i][j] -= l * A[k][j]
            b[i] -= l * b[k]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        v = b[i]
        for j in range(i + 1, n):
            v -= A[i][j] * x[j]
        x[i] = v / A[i][i]
    return tuple(x)


def _systems(n, count=40, seed=3):
    rng = np.random.default_rng(seed + n)
    for _ in range(count):
        X = rng.standard_normal((4 * n, n)) * rng.uniform(0.01, 10.0, n)
        A = X.T @ X
        yield A, tuple(float(A[i, j]) for i in range(n) for j in range(i, n)), \
            tuple(float(v) for v in rng.standard_normal(n))


@pytest.mark.parametrize("n", (3, 4, 5))
def test_the_ridged_solver_is_numpys_solve_and_its_loops_to_the_bit(n):
    solve = numerics.ridged_solver(n)
    for ridge in (1e-9, 1e-4, 0.3):
        for A, S, q in _systems(n):
            got = solve(S, q, ridge)
            assert np.allclose(got, np.linalg.solve(A + ridge * np.eye(n), q), rtol=1e-9, atol=1e-12)
            assert got == _loop_solve(S, q, ridge)


def test_the_c_solver_is_the_python_s_to_the_bit():
    _, lib = library()
    lib.mgl_solve_ridged.restype = None
    lib.mgl_solve_ridged.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                     ctypes.c_double, ctypes.c_void_p]
    for n in (3, 4, 5):
        for ridge in (1e-9, 1e-4):
            for _, S, q in _systems(n, 20):
                x = (ctypes.c_double * n)()
                lib.mgl_solve_ridged(n, (ctypes.c_double * len(S))(*S), (ctypes.c_double * n)(*q),
                                     ridge, x)
                assert tuple(x) == numerics.ridged_solver(n)(S, q, ridge)
