"""Same-step autoreset: the step that ends an episode returns the next episode's first
observation; the last observation of the finished one is in infos["final_obs"]."""

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers.vector import DictInfoToList, RecordEpisodeStatistics

import gpucur

N = 6


def short_maze(**kw):
    # 2100 tics at 100 tics a step: every episode is truncated at step 21.
    return gpucur.make_vec("maze", N, task="dense", action_repeat=100, backend="cpu", **kw)


def test_metadata_declares_same_step():
    assert short_maze().metadata["autoreset_mode"] == AutoresetMode.SAME_STEP


def test_truncation_autoreset_and_final_obs():
    env = short_maze()
    steps = env.metadata["max_episode_steps"]
    assert steps == 21
    prev, infos = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for t in range(steps):
        obs, r, te, tr, infos = env.step(rng.integers(0, 4, N))
        if t < steps - 1:
            assert not (te | tr).any() and "final_obs" not in infos
            prev = obs
    assert tr.all() and not te.any()
    assert infos["_final_obs"].all() and infos["_final_info"].all()
    for e in range(N):
        fin = infos["final_obs"][e]
        assert fin.shape == (4, 42, 42) and fin.dtype == np.uint8
        # The final observation continues the previous one's stack by one frame ...
        assert np.array_equal(fin[:3], prev[e][1:])
        # ... and the returned one starts a new episode: empty older frames, a fresh view.
        assert not obs[e][:3].any() and obs[e][3].any()
    assert (infos["episode_length"] == 0).all() and (infos["episode_index"] == 1).all()
    assert (infos["final_info"]["episode_length"] == steps).all()
    assert infos["final_info"]["_episode_length"].all()


def test_terminated_on_success():
    # The dense task spawns some envs near the goal; forward steps between random ones reach
    # it within a few steps in some of 128 envs.
    env = gpucur.make_vec("maze", 128, task="dense", backend="cpu")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    seen = False
    for t in range(525):
        obs, r, te, tr, infos = env.step(rng.integers(0, 4, 128) if t % 2 else np.ones(128, int))
        if te.any():
            seen = True
            e = int(np.flatnonzero(te)[0])
            assert infos["_final_obs"][e] and infos["final_info"]["success"][e]
            assert r[e] > 0
            assert infos["final_info"]["episode_return"][e] >= r[e]
            break
    assert seen


def test_gymnasium_vector_wrappers():
    """Gymnasium has no checker for vector envs; its vector wrappers read the SAME_STEP
    autoreset and the info masks, so run the env through them."""
    env = RecordEpisodeStatistics(short_maze())
    env.reset(seed=0)
    for _ in range(21):
        _, _, _, _, infos = env.step(env.action_space.sample())
    assert infos["_episode"].all() and (infos["episode"]["l"] == 21).all()
    np.testing.assert_allclose(infos["episode"]["r"], infos["final_info"]["episode_return"], atol=1e-6)
    listed = DictInfoToList(short_maze())
    _, infos = listed.reset(seed=0)
    assert isinstance(infos, list) and len(infos) == N and "x" in infos[0]
    env = gym.make_vec("gpucur/MyWayHome-Dense-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
