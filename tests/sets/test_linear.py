"""Emptiness of linear systems: answers worked out by hand, and a property test against
exact Fourier-Motzkin elimination in rational arithmetic (an independent method)."""

from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hhv.sets.linear import Emptiness, LinearSystem


def decide(n, rows, equalities=()):
    return LinearSystem.of(n, rows, equalities).decide()


def test_answers_by_hand():
    assert decide(1, [([1], 3, False), ([-1], -3, False)]).status is Emptiness.NONEMPTY  # x = 3
    assert decide(1, [([1], 3, True), ([-1], -3, False)]).status is Emptiness.EMPTY    # x<3<=x
    assert decide(1, [([1], 2, False), ([-1], -3, False)]).status is Emptiness.EMPTY   # 3<=x<=2
    assert decide(2, [([1, 0], 2, True)], [([0, 1], 5)]).status is Emptiness.NONEMPTY
    assert decide(2, [], [([0, 1], 5), ([0, 2], 11)]).status is Emptiness.EMPTY        # y=5, 5.5
    assert decide(3, []).status is Emptiness.NONEMPTY
    assert decide(1, [([0], -1, False)]).status is Emptiness.EMPTY                       # 0 <= -1
    assert decide(1, [([0], 0, True)]).status is Emptiness.EMPTY                         # 0 < 0


def test_a_nonempty_answer_carries_a_point_that_satisfies_every_row():
    found = decide(2, [([1, 1], 1, True), ([-1, 0], 0, False), ([0, -1], 0, False)])
    assert found.status is Emptiness.NONEMPTY
    x = found.point
    assert x[0] + x[1] < 1 and x[0] >= 0 and x[1] >= 0


def _fourier_motzkin_nonempty(n, rows) -> bool:
    rows = [([Fraction(v) for v in a], Fraction(b), strict) for a, b, strict in rows]
    for j in range(n):
        upper = [r for r in rows if r[0][j] > 0]
        lower = [r for r in rows if r[0][j] < 0]
        rows = [r for r in rows if r[0][j] == 0]
        for a_p, b_p, s_p in upper:
            for a_n, b_n, s_n in lower:
                scale_p, scale_n = -a_n[j], a_p[j]
                rows.append(([scale_p * u + scale_n * v for u, v in zip(a_p, a_n)],
                             scale_p * b_p + scale_n * b_n, s_p or s_n))
    return all((b > 0) if strict else (b >= 0) for _a, b, strict in rows)


row = st.tuples(st.lists(st.integers(-3, 3), min_size=3, max_size=3), st.integers(-5, 5),
                st.booleans())


@settings(max_examples=400, deadline=None)
@given(st.integers(1, 3), st.lists(row, min_size=1, max_size=6))
def test_never_empty_when_nonempty_and_back(n, drawn):
    rows = [(a[:n], b, strict) for a, b, strict in drawn]
    found = decide(n, rows)
    exact = _fourier_motzkin_nonempty(n, rows)
    if found.status is Emptiness.EMPTY:
        assert not exact, rows
    elif found.status is Emptiness.NONEMPTY:
        assert exact, rows
        A = np.array([r[0] for r in rows], dtype=float)
        values = A @ found.point - np.array([r[1] for r in rows], dtype=float)
        strict = np.array([r[2] for r in rows])
        assert np.all(values[strict] < 0) and np.all(values[~strict] <= 1e-9)
