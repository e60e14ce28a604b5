"""Spaces, shapes, dtypes, ids and infos."""

import gymnasium as gym
import numpy as np
import pytest

import gpucur


@pytest.mark.parametrize("kind,actions", [("maze", 4), ("platformer", 14)])
def test_spaces_and_dtypes(kind, actions):
    env = gpucur.make_vec(kind, 5, backend="cpu")
    assert env.single_observation_space == gym.spaces.Box(0, 255, (4, 42, 42), np.uint8)
    assert env.single_action_space == gym.spaces.Discrete(actions)
    assert env.observation_space.shape == (5, 4, 42, 42)
    assert env.observation_space.dtype == np.uint8
    assert env.action_space == gym.spaces.MultiDiscrete([actions] * 5)
    obs, infos = env.reset(seed=3)
    assert obs.shape == (5, 4, 42, 42) and obs.dtype == np.uint8 and obs.flags.writeable
    assert env.observation_space.contains(obs)
    obs, r, te, tr, infos = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert r.dtype == np.float32 and r.shape == (5,)
    assert te.dtype == np.bool_ and tr.dtype == np.bool_ and te.shape == tr.shape == (5,)
    for k, v in infos.items():
        assert isinstance(v, np.ndarray) and v.shape == (5,), k
    env.close()


def test_info_fields():
    maze = gpucur.make_vec("maze", 3, task="dense", backend="cpu")
    _, infos = maze.reset(seed=0)
    for k in ("x", "y", "heading", "room", "visited_rooms", "episode_return", "episode_length", "success"):
        assert k in infos, k
    assert infos["success"].dtype == np.bool_
    assert (infos["visited_rooms"] == 1).all() and (infos["episode_length"] == 0).all()
    assert ((infos["heading"] >= 0) & (infos["heading"] < 360)).all()
    plat = gpucur.make_vec("platformer", 3, level=2, backend="cpu")
    _, infos = plat.reset(seed=0)
    for k in ("x", "y", "distance", "episode_return", "episode_length"):
        assert k in infos, k


def test_registered_ids():
    ids = gpucur.env_ids()
    for i in ("gpucur/MyWayHome-Sparse-v0", "gpucur/MyWayHome-VerySparse-Noise-NoReward-v0",
              "gpucur/Platformer-Level3-NoReward-v0"):
        assert i in ids and i in gym.registry
    assert len(ids) == 3 * 4 + 3 * 2
    env = gym.make_vec("gpucur/MyWayHome-Sparse-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(env, gpucur.GpucurVectorEnv) and env.num_envs == 4
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 4, 42, 42)
    plat = gym.make_vec("gpucur/Platformer-Level1-v0", num_envs=2)
    assert plat.single_action_space.n == 14


def test_render_rgb():
    maze = gpucur.make_vec("maze", 2, backend="cpu", render_mode="rgb_array")
    maze.reset(seed=0)
    frames = maze.render()
    assert len(frames) == 2 and frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8
    assert frames[0].std() > 0
    plat = gpucur.make_vec("platformer", 3, backend="cpu", render_mode="rgb_array", render_envs=1)
    plat.reset(seed=0)
    (frame,) = plat.render()
    assert frame.shape == (204, 240, 3) and frame.std() > 0
    assert gpucur.make_vec("maze", 1, backend="cpu").render() is None


def test_bad_config_raises():
    with pytest.raises(ValueError, match="noise"):
        gpucur.make_vec("platformer", 2, noise=True, backend="cpu")
    with pytest.raises(ValueError, match="env must be"):
        gpucur.make_vec("doom", 2)
    with pytest.raises(ValueError, match="backend"):
        gpucur.make_vec("maze", 2, backend="tpu")
    with pytest.raises(ValueError):
        gpucur.make_vec("maze", 0)
