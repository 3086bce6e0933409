"""Argument checking (mano_core.validate) and the public functions that use it."""

import numpy as np
import pytest

import mano_core as mc
from mano_core.validate import batched, float_array


@pytest.mark.parametrize("x, match", [
    ("abc", "expected real numbers"),
    ([1.0, "2"], "expected real numbers"),
    ([[1.0, 2.0], [3.0]], "not a numeric array"),
    (10 ** 400, "expected real numbers"),
    (np.array([1 + 2j]), "complex numbers"),
    (np.array([np.nan]), "contains NaN"),
    (np.array([1e300]), "not a numeric array"),  # overflows float32
])
def test_float_array_refuses_with_the_name(x, match):
    with pytest.raises(ValueError, match=f"arg: .*{match}|arg: {match}"):
        float_array("arg", x, dtype=np.float32)


def test_float_array_shape_and_range():
    assert float_array("a", [[1, 2, 3]], (None, 3)).dtype == np.float64
    with pytest.raises(ValueError, match=r"a: expected shape \(T, 3\), got \(1, 2\)"):
        float_array("a", [[1, 2]], (None, 3))
    with pytest.raises(ValueError, match=r"a: expected shape \(3,\)"):
        float_array("a", [1, 2], (3,))
    with pytest.raises(ValueError, match=r"values must lie in \[-5, 5\], got 6"):
        float_array("a", [1, -6], max_abs=5)
    assert float_array("a", np.ones(2, np.float32), dtype=None).dtype == np.float32


def test_batched():
    a, single = batched("x", [1, 2, 3], 3)
    assert single and a.shape == (3,)
    with pytest.raises(ValueError, match=r"x: expected shape \(3,\) or \(B, 3\)"):
        batched("x", np.zeros((2, 2, 3)), 3)
    assert batched("x", None, 3) == (None, True)


@pytest.mark.parametrize("call, match", [
    (lambda m: m.forward(None, np.zeros(45), transl=[10 ** 400, 0, 0]), "transl"),
    (lambda m: m.forward(None, ["x"] * 45), "hand_pose"),
    (lambda m: m.forward(np.full(10, np.inf), np.zeros(45)), "betas: contains NaN"),
    (lambda m: mc.mirror_pose(["a", "b", "c"]), "pose: expected real numbers"),
    (lambda m: mc.mirror_pose(np.array([np.nan, 0, 0])), "pose: contains NaN"),
    (lambda m: mc.mirror_points([1 + 1j, 0, 0]), "points: expected real numbers"),
    (lambda m: m.pose_from_pca(np.zeros(46)), "coeffs"),
])
def test_public_functions_raise_value_error(model, call, match):
    with pytest.raises(ValueError, match=match):
        call(model)


def test_mirror_keeps_float32():
    assert mc.mirror_pose(np.zeros(45, np.float32)).dtype == np.float32
    assert mc.mirror_points(np.zeros((2, 3), np.float32)).dtype == np.float32
