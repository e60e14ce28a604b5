"""Seeds: the same seed gives the same trajectory, another seed another one; and the bytes a
Python agent sees are the Rust env's (the CPU twin, and wgpu on whatever adapter there is)."""

import numpy as np
import pytest

import gpucur
from gpucur._gpucur import reference_rollout
from conftest import random_actions, rollout, wgpu_or_skip

# (env, settings, action range): the platformer walks right (actions 7..10) so that enemies
# spawn, whose wake-up timers are the only thing its seed draws.
CASES = [
    ("maze", dict(task="dense"), (0, 4)),
    ("maze", dict(task="sparse", noise=True), (0, 4)),
    ("platformer", dict(level="1"), (7, 11)),
]


@pytest.mark.parametrize("kind,kw,n_act", CASES)
def test_same_seed_same_trajectory(kind, kw, n_act):
    env = gpucur.make_vec(kind, 6, backend="cpu", **kw)
    acts = random_actions(6, n_act, 200)
    a, b, c = rollout(env, 7, acts), rollout(env, 7, acts), rollout(env, 8, acts)
    assert a == b
    assert a != c


def test_reset_without_seed_moves_on():
    env = gpucur.make_vec("maze", 4, task="dense", backend="cpu", seed=11)
    first, _ = env.reset()
    second, _ = env.reset()
    again, _ = env.reset(seed=11)
    assert np.array_equal(first, again) and not np.array_equal(first, second)


def _reference(kind, kw, n, backend, seed, acts):
    return reference_rollout(
        kind, n, kw.get("task", "sparse"), "mywayhome", kw.get("level", "1"),
        kw.get("noise", False), False, None, backend, seed, acts.astype("<u4").tobytes(),
    )


@pytest.mark.parametrize("kind,kw,n_act", CASES)
def test_python_equals_rust_cpu_twin(kind, kw, n_act):
    acts = random_actions(8, n_act, 80, seed=5)
    env = gpucur.make_vec(kind, 8, backend="cpu", **kw)
    assert rollout(env, 21, acts) == _reference(kind, kw, 8, "cpu", 21, acts)


@pytest.mark.parametrize("kind,kw,n_act", CASES)
def test_python_on_wgpu_equals_rust_cpu_twin(kind, kw, n_act):
    wgpu_or_skip()
    acts = random_actions(8, n_act, 40, seed=6)
    env = gpucur.make_vec(kind, 8, backend="wgpu", **kw)
    assert env.backend == "wgpu"
    assert rollout(env, 22, acts) == _reference(kind, kw, 8, "cpu", 22, acts)
