"""Actions: any integer array is taken; a wrong shape, dtype or value raises, naming it."""

import numpy as np
import pytest

import gpucur


@pytest.fixture
def env():
    e = gpucur.make_vec("maze", 4, backend="cpu")
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("dtype", [np.int8, np.uint8, np.int16, np.int32, np.uint32, np.int64, np.uint64])
def test_integer_dtypes_accepted(env, dtype):
    obs_a = env.step(np.array([0, 1, 2, 3], dtype=dtype))[0]
    env.reset(seed=0)
    obs_b = env.step([0, 1, 2, 3])[0]
    assert np.array_equal(obs_a, obs_b)


def test_wrong_shape(env):
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(3, np.int64))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((4, 1), np.int64))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.int64(1))


@pytest.mark.parametrize("bad", [np.zeros(4, np.float32), np.zeros(4, bool), np.array(["a"] * 4)])
def test_wrong_dtype(env, bad):
    with pytest.raises(TypeError, match="integer"):
        env.step(bad)


@pytest.mark.parametrize("value,dtype", [(4, np.int64), (-1, np.int64), (255, np.uint8), (2**40, np.int64)])
def test_out_of_range(env, value, dtype):
    acts = np.array([0, 1, value, 0], dtype=dtype)
    with pytest.raises(ValueError, match=f"action {value} of env 2 is out of range"):
        env.step(acts)


def test_step_before_reset_and_after_close():
    e = gpucur.make_vec("maze", 2, backend="cpu")
    with pytest.raises(RuntimeError, match="reset"):
        e.step([0, 0])
    e.reset(seed=0)
    e.close()
    with pytest.raises(RuntimeError, match="closed"):
        e.step([0, 0])


def test_bad_seed():
    e = gpucur.make_vec("maze", 2, backend="cpu")
    with pytest.raises(ValueError, match="seed"):
        e.reset(seed=-1)
    with pytest.raises(TypeError, match="seed"):
        e.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="options"):
        e.reset(seed=0, options={"x": 1})
