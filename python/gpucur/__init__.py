"""gpucur: curiosity-driven RL envs (a Doom-like maze after ViZDoom's MyWayHome, a
Mario-like platformer) that step thousands of instances per call, bit-identical on the CPU
twin and on wgpu, as a Gymnasium vector env.

>>> import gpucur
>>> envs = gpucur.make_vec("maze", 1024, task="dense")
>>> obs, infos = envs.reset(seed=0)        # obs: uint8 (1024, 4, 42, 42)

Importing gpucur registers the ids ``gpucur/MyWayHome-{Dense,Sparse,VerySparse}[-Noise][-NoReward]-v0``
and ``gpucur/Platformer-Level{1,2,3}[-NoReward]-v0`` for ``gymnasium.make_vec``.
"""

from __future__ import annotations

from gpucur._gpucur import VERSION as _NATIVE_VERSION
from gpucur.registration import env_ids, register_envs
from gpucur.vector import GpucurVectorEnv

__version__ = _NATIVE_VERSION
__all__ = ["GpucurVectorEnv", "env_ids", "make_vec", "register_envs"]


def make_vec(
    env: str = "maze",
    num_envs: int = 1,
    *,
    task: str | None = None,
    level: str | int | None = None,
    map: str | None = None,
    noise: bool = False,
    no_reward: bool = False,
    action_repeat: int | None = None,
    backend: str = "auto",
    seed: int = 0,
    render_mode: str | None = None,
    render_envs: int | None = None,
) -> GpucurVectorEnv:
    """Build ``num_envs`` envs as one :class:`gymnasium.vector.VectorEnv`.

    env: ``"maze"`` or ``"platformer"``. task (maze): ``"dense"``, ``"sparse"`` (default),
    ``"very-sparse"`` or a task of the map. map (maze): ``"mywayhome"`` (default),
    ``"pretrain"`` or a map file. level (platformer): ``1``, ``2``, ``3`` or a level file.
    noise (maze): a fixed 40% region of each frame is fresh white noise. no_reward: extrinsic
    reward 0, episodes run to the time limit. action_repeat: engine tics per step (maze 4,
    platformer 6). backend: ``"auto"`` (a hardware GPU if there is one, else the CPU twin),
    ``"cpu"`` or ``"wgpu"`` (any adapter, lavapipe included). seed: used by the first
    ``reset()`` without a seed. render_mode ``"rgb_array"``: ``render()`` returns pictures of
    the first ``render_envs`` envs (all by default).
    """
    return GpucurVectorEnv(
        env,
        num_envs,
        task=task,
        level=level,
        map=map,
        noise=noise,
        no_reward=no_reward,
        action_repeat=action_repeat,
        backend=backend,
        seed=seed,
        render_mode=render_mode,
        render_envs=render_envs,
    )


register_envs()
