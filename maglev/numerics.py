"""The estimators' shared numerics: the ridged solve of normal equations and its pivot ratios.

A symmetric n x n matrix is passed as its upper triangle by rows (n (n + 1) / 2 entries). C twin:
``native/controller/numerics.c``, the same operations in the same order (equal to the bit).
"""
from __future__ import annotations

from functools import lru_cache


def _solver_source(n: int) -> str:
    """Python source of ``ridged_solver(n)``: ``mgl_solve_ridged``'s Gaussian elimination without
    pivoting and back substitution, unrolled (a Python loop costs about three times as much).
    """
    a = [[f"a{i}_{j}" for j in range(n)] for i in range(n)]
    lines = [f"def solve(S, q, ridge):",
             f"    {', '.join(a[i][j] for i in range(n) for j in range(i, n))}, = S",
             f"    {', '.join(f'b{i}' for i in range(n))}, = q"]
    lines += [f"    {a[i][i]} += ridge" for i in range(n)]
    for k in range(n):
        for i in range(k + 1, n):
            lines.append(f"    l = {a[k][i]} / {a[k][k]}")
            lines += [f"    {a[i][j]} -= l * {a[k][j]}" for j in range(i, n)]
            lines.append(f"    b{i} -= l * b{k}")
    for i in range(n - 1, -1, -1):
        terms = "".join(f" - {a[i][j]} * x{j}" for j in range(i + 1, n))
        lines.append(f"    x{i} = (b{i}{terms}) / {a[i][i]}")
    lines.append(f"    return ({', '.join(f'x{i}' for i in range(n))},)")
    return "\n".join(lines) + "\n"


@lru_cache(maxsize=None)
def ridged_solver(n: int):
    """The solver (S, q, ridge) -> x of (S + ridge I) x = q, symmetric positive definite n x n (S the
    upper triangle by rows, ridge [-] added to the diagonal).
    """
    namespace: dict = {}
    exec(compile(_solver_source(n), f"<maglev.numerics.ridged_solver({n})>", "exec"), namespace)
    return namespace["solve"]


def identification(S, n: int, least: float) -> float:
    """How well normal equations determine every coefficient [-].

    ``S``: the upper triangle of a symmetric n x n matrix (unridged); ``least`` [-]: stop at the
    first ratio not above it.

    Returns
    -------
    float
        The smallest ratio of an elimination pivot to its diagonal entry (1 - R^2 of a regressor on
        those before it), 0 for a diagonal entry that is not positive.
    """
    A, r = [], 0
    for i in range(n):
        A.append([0.0] * i + list(S[r:r + n - i]))
        r += n - i
    diag = [A[i][i] for i in range(n)]
    worst = 1.0
    for k in range(n):
        Ak = A[k]
        if not diag[k] > 0.0:
            return 0.0
        ratio = Ak[k] / diag[k]
        if ratio < worst:
            worst = ratio
        if not ratio > least:
            return worst
        for i in range(k + 1, n):
            Ai = A[i]
            l = Ak[i] / Ak[k]
            for j in range(i, n):
                Ai[j] -= l * Ak[j]
    return worst
