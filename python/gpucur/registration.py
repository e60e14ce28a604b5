"""Gymnasium ids for gpucur's tasks and levels (registered when ``gpucur`` is imported)."""

from __future__ import annotations

import gymnasium

MAZE_TASKS = {"Dense": "dense", "Sparse": "sparse", "VerySparse": "very-sparse"}
LEVELS = ("1", "2", "3")


def _variants():
    for name, task in MAZE_TASKS.items():
        for noise in (False, True):
            for no_reward in (False, True):
                suffix = ("-Noise" if noise else "") + ("-NoReward" if no_reward else "")
                kwargs = dict(env="maze", task=task, noise=noise, no_reward=no_reward)
                yield f"gpucur/MyWayHome-{name}{suffix}-v0", kwargs
    for level in LEVELS:
        for no_reward in (False, True):
            suffix = "-NoReward" if no_reward else ""
            kwargs = dict(env="platformer", level=level, no_reward=no_reward)
            yield f"gpucur/Platformer-Level{level}{suffix}-v0", kwargs


def env_ids() -> list[str]:
    """Every registered id."""
    return [i for i, _ in _variants()]


def _vector_entry_point(num_envs: int = 1, **kwargs):
    from gpucur import make_vec

    return make_vec(num_envs=num_envs, **kwargs)


def register_envs() -> None:
    """Register every id with a vector entry point (``gymnasium.make_vec``); no single-env
    entry point: these envs only exist as batches."""
    for env_id, kwargs in _variants():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            vector_entry_point=_vector_entry_point,
            kwargs=kwargs,
            disable_env_checker=True,
        )
