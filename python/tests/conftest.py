"""Shared helpers of the Python tests (run with `pytest python/tests`)."""

import os

import numpy as np
import pytest

import gpucur


def wgpu_or_skip():
    """A 1-env wgpu batch, or a skip (a failure where GPUCUR_REQUIRE_WGPU=1, as in CI, which
    installs lavapipe)."""
    try:
        return gpucur.make_vec("maze", 1, backend="wgpu")
    except Exception as e:  # no adapter at all
        if os.environ.get("GPUCUR_REQUIRE_WGPU") == "1":
            raise
        pytest.skip(f"no wgpu adapter: {e}")


def random_actions(num_envs, action_range, steps, seed=0):
    """Uniform actions in `action_range` (an int n for 0..n, or a (low, high) pair)."""
    low, high = (0, action_range) if np.isscalar(action_range) else action_range
    return np.random.default_rng(seed).integers(low, high, size=(steps, num_envs))


def rollout(env, seed, actions):
    """Bytes of the reset observation, then per step obs, rewards, terminated, truncated: the
    layout of gpucur._gpucur.reference_rollout."""
    obs, _ = env.reset(seed=seed)
    parts = [obs.tobytes()]
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        parts += [obs.tobytes(), r.tobytes(), te.astype("<u4").tobytes(), tr.astype("<u4").tobytes()]
    return b"".join(parts)
