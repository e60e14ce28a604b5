"""gpucur's batched envs as a :class:`gymnasium.vector.VectorEnv`.

One native batch (``gpucur._gpucur.RawEnv``) steps every env in one call, on the CPU twin or
on wgpu. The observation batch is copied once, from the env's buffer into a fresh
``bytearray`` that numpy wraps without a second copy, so each step's array is new and
writable. Episodes auto-reset inside the same ``step`` (``AutoresetMode.SAME_STEP``): the
observation of an env whose episode ended is the first one of its next episode, and the last
observation of the finished episode is in ``infos["final_obs"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gpucur._gpucur import RawEnv

STACK, FRAME = 4, 42
OBS_SHAPE = (STACK, FRAME, FRAME)
_FLAG_SUCCESS = 1
_DEFAULTS = {"task": "sparse", "map": "mywayhome", "level": "1"}


def _columns(cols) -> dict[str, np.ndarray]:
    return {name: np.frombuffer(raw, dtype=dt) for name, dt, raw in cols}


class GpucurVectorEnv(VectorEnv):
    """``num_envs`` instances of the maze or the platformer, stepped as one batch.

    See :func:`gpucur.make_vec` for the arguments.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"]}

    def __init__(
        self,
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
    ):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if action_repeat is not None and (int(action_repeat) != action_repeat or action_repeat < 1):
            raise ValueError(f"action_repeat must be a positive int, got {action_repeat!r}")
        self._raw = RawEnv(
            str(env),
            int(num_envs),
            str(task if task is not None else _DEFAULTS["task"]),
            str(map if map is not None else _DEFAULTS["map"]),
            str(level if level is not None else _DEFAULTS["level"]),
            bool(noise),
            bool(no_reward),
            None if action_repeat is None else int(action_repeat),
            str(backend),
        )
        self.num_envs = int(num_envs)
        self.kind = self._raw.kind
        self.backend = self._raw.backend
        self.render_mode = render_mode
        self._render_envs = self.num_envs if render_envs is None else int(render_envs)
        self._num_actions = self._raw.num_actions
        self._next_seed = self._check_seed(seed)
        self._needs_reset = True
        self.single_observation_space = spaces.Box(0, 255, OBS_SHAPE, np.uint8, seed=seed)
        self.single_action_space = spaces.Discrete(self._num_actions, seed=seed)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(self.metadata)
        self.metadata.update(
            action_names=self._raw.action_names,
            max_episode_steps=self._raw.max_episode_steps,
            backend=self.backend,
            device=self._raw.device,
        )

    # --- gymnasium API -------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a new episode in every env. ``seed=s`` gives the same trajectories for the same
        actions every time; ``seed=None`` uses the next seed (the ``seed`` of ``make_vec`` first).
        """
        if options:
            raise ValueError(f"reset: unknown options {sorted(options)} (gpucur takes none)")
        seed = self._next_seed if seed is None else self._check_seed(seed)
        self._next_seed = (seed + 1) % 2**32
        obs = self._obs(self._raw.reset(seed))
        self._needs_reset = False
        return obs, self._infos()

    def step(self, actions):
        """One agent step of every env; ``actions`` is any integer array of shape (num_envs,)."""
        if self._raw is None:
            raise RuntimeError("step on a closed gpucur env")
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        acts = self._check_actions(actions)
        obs, rew, term, trunc = self._raw.step(acts.tobytes())
        obs = self._obs(obs)
        rewards = np.frombuffer(rew, dtype="<f4").astype(np.float32)
        terminated = np.frombuffer(term, dtype="<u4") != 0
        truncated = np.frombuffer(trunc, dtype="<u4") != 0
        infos = self._infos()
        self._add_finished(infos, terminated | truncated)
        return obs, rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """RGB pictures (H, W, 3) of the first ``render_envs`` envs (all by default): the maze's
        160×120 view (grey, the frame the observation is downscaled from) or the platformer's
        240×204 screen."""
        if self.render_mode is None or self._raw is None:
            return None
        out = []
        for e in range(min(self._render_envs, self.num_envs)):
            h, w, rgb = self._raw.render(e)
            out.append(np.frombuffer(rgb, np.uint8).reshape(h, w, 3).copy())
        return tuple(out)

    def close_extras(self, **kwargs: Any) -> None:
        self._raw = None

    # --- helpers -------------------------------------------------------------------------
    @staticmethod
    def _check_seed(seed) -> int:
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
            raise TypeError(
                f"seed must be one int in [0, 2**32) (gpucur derives every env's seed from it), "
                f"got {type(seed).__name__}"
            )
        if not 0 <= int(seed) < 2**32:
            raise ValueError(f"seed must be in [0, 2**32), got {seed}")
        return int(seed)

    def _check_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        if a.dtype.kind not in "iu":
            raise TypeError(f"actions must be an integer array, got dtype {a.dtype}")
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {a.shape}")
        bad = (a < 0) | (a >= self._num_actions)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(
                f"action {a[i]} of env {i} is out of range: the {self.kind} env has "
                f"{self._num_actions} actions (0..{self._num_actions - 1})"
            )
        return a.astype("<u4", copy=False)

    def _obs(self, raw) -> np.ndarray:
        return np.frombuffer(raw, dtype=np.uint8).reshape((self.num_envs,) + OBS_SHAPE)

    def _infos(self) -> dict[str, Any]:
        """Every env's current fields, each with the all-true ``_`` mask gymnasium's vector
        wrappers expect (``DictInfoToList`` of gymnasium 1.1 requires it)."""
        infos = _columns(self._raw.infos())
        if "success" in infos:
            infos["success"] = infos["success"] != 0
        every = np.ones(self.num_envs, dtype=bool)
        infos.update({f"_{k}": every for k in list(infos)})
        return infos

    def _add_finished(self, infos: dict[str, Any], done: np.ndarray) -> None:
        """Final observations and the finished episodes' statistics (``final_obs``,
        ``final_info``, each with its ``_`` mask, as gymnasium's SAME_STEP envs do). The key
        ``episode`` is left to ``gymnasium.wrappers.vector.RecordEpisodeStatistics``."""
        fin = _columns(self._raw.take_finished())
        if not done.any() and len(fin["env"]) == 0:
            return
        n, idx = self.num_envs, fin["env"].astype(np.intp)
        mask = np.zeros(n, dtype=bool)
        mask[idx] = True
        final = {
            "episode_return": np.zeros(n, np.float32),
            "episode_length": np.zeros(n, np.int32),
            "success": np.zeros(n, bool),
        }
        final["episode_return"][idx] = fin["return"]
        final["episode_length"][idx] = fin["length"]
        final["success"][idx] = (fin["flags"] & _FLAG_SUCCESS) != 0
        metric = "visited_rooms" if self.kind == "maze" else "distance"
        final[metric] = np.zeros(n, np.int32)
        final[metric][idx] = fin["metric"]
        final.update({f"_{k}": mask for k in list(final)})
        final_obs = np.full(n, None, dtype=object)
        for e in np.flatnonzero(done):
            raw = self._raw.final_observation(int(e))
            final_obs[e] = np.frombuffer(raw, np.uint8).reshape(OBS_SHAPE)
        infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
        infos["final_info"], infos["_final_info"] = final, mask
