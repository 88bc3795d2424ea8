"""fo_envs.core.floats: scalar and array forms of one operation give the same bits."""

from __future__ import annotations

import numpy as np

from fo_envs.core.floats import clip, square_as_pow


def test_square_as_pow_is_pythons_square_not_numpys():
    rng = np.random.default_rng(0)
    x = rng.normal(size=100_000) * 10.0 ** rng.integers(-8, 4, 100_000)
    python = np.array([v ** 2 for v in x.tolist()])
    np.testing.assert_array_equal(square_as_pow(x), python)
    np.testing.assert_array_equal(square_as_pow(x), [np.float64(v) ** 2 for v in x])  # a NumPy scalar's
    # why it exists: NumPy's array square is x * x, which rounds differently now and then
    assert np.count_nonzero(x ** 2 != python) > 0
    assert square_as_pow(x.reshape(100, 1000)).shape == (100, 1000)


def test_clip_is_np_clip():
    for x in (-2.0, -1.0, -0.5, -0.0, 0.0, 0.5, 1.0, 2.0, float("nan")):
        assert np.array_equal(clip(x, 1.0), np.clip(x, -1.0, 1.0), equal_nan=True)
        assert np.signbit(clip(x, 1.0)) == np.signbit(np.clip(x, -1.0, 1.0))
