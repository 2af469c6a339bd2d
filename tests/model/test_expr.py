"""Typed expressions: affine decomposition and evaluation on small hand-made cases."""

import numpy as np

from hhv.model import expr as E


def var(name, dim, index=None):
    shape = (dim, 1) if index is None else (1, 1)
    return E.Var(shape, None, name, E.VarKind.STATE, dim, index)


def const(value):
    value = np.atleast_2d(np.asarray(value, dtype=float))
    return E.Const(value.shape, None, value)


def test_affine_form_of_matrix_times_vector_plus_constant():
    M = np.array([[1.0, 2.0], [3.0, 4.0]])
    x = var("x", 2)
    expr = E.Add((2, 1), None, (E.Mul((2, 1), None, const(M), x), const([[1.0], [-1.0]])))
    form = E.affine_form(expr)
    assert np.array_equal(form.coefficients["x"], M)
    assert np.array_equal(form.constant, [[1.0], [-1.0]])


def test_affine_form_of_component_and_scaling():
    x = var("x", 3, index=2)
    expr = E.Mul((1, 1), None, x, const(5.0))
    form = E.affine_form(expr)
    assert np.array_equal(form.coefficients["x"], [[0.0, 0.0, 5.0]])


def test_product_of_variables_is_not_affine():
    x, y = var("x", 1, 0), var("y", 1, 0)
    assert E.affine_form(E.Mul((1, 1), None, x, y)) is None
    assert E.affine_form(E.Apply((1, 1), None, "sin", x)) is None


def test_block_of_components_stacks_coefficients():
    x = var("x", 2)
    rows = ((var("x", 2, 1),), (E.Neg((1, 1), None, var("x", 2, 0)),))
    form = E.affine_form(E.Block((2, 1), None, rows))
    assert np.array_equal(form.coefficient("x", 2), [[0, 1], [-1, 0]])
    assert x.dim == 2


def test_evaluate_matches_numpy():
    theta = var("a", 1, 0)
    expr = E.Mul((1, 1), None, E.Apply((1, 1), None, "cos", theta), const(2.0))
    assert np.isclose(E.evaluate(expr, {"a": [np.pi / 3]})[0, 0], 1.0)
    assert E.variables(expr) == {"a"}


def test_a_matrix_times_a_scalar_form_is_not_taken_for_a_column():
    """eye(2) * x.a is a matrix whose entries are affine, not a column of affine
    functions: atom_polynomial says None (it once raised a shape error), and a column
    times the scalar form stays a column."""
    a = var("x", 2, index=0)
    assert E.atom_polynomial(E.Mul((2, 2), None, const(np.eye(2)), a)) is None
    column = E.atom_polynomial(E.Mul((2, 1), None, const([[1.0], [2.0]]), a))
    assert np.array_equal(column.terms[()].coefficients["x"], [[1.0, 0.0], [2.0, 0.0]])
