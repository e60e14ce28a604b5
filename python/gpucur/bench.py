"""Agent steps per second from Python: gpucur's vector env beside EnvPool's MyWayHome.

    python -m gpucur.bench --env maze --num-envs 1,64,1024,4096 [--backend cpu|wgpu|auto]

For each batch size it times ``env.step(actions)`` through the Gymnasium API (actions drawn
before the clock starts, infos included) and, on its own, the one copy of the observation
batch that each step makes (``RawEnv.observations``), and prints both. Where EnvPool is
installed, it times ``envpool.make("MyWayHome-v1")`` at the same sizes with as many threads as
gpucur's CPU path uses, and prints the ratio. EnvPool runs one ViZDoom engine per env (about
10 MB of memory each: 11 GB at 1024, measured), so sizes above ``--envpool-max-envs`` are left out,
and said so.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import gpucur
from gpucur._gpucur import cpu_threads


def _timed(step, seconds: float, min_steps: int = 5) -> tuple[int, float]:
    """Call ``step(i)`` until ``seconds`` passed (at least ``min_steps`` times)."""
    n, t0 = 0, time.perf_counter()
    while True:
        step(n)
        n += 1
        dt = time.perf_counter() - t0
        if n >= min_steps and dt >= seconds:
            return n, dt


def bench_gpucur(kind: str, num_envs: int, backend: str, seconds: float, task: str | None) -> dict:
    kw = {"task": task} if kind == "maze" and task else {}
    env = gpucur.make_vec(kind, num_envs, backend=backend, **kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = rng.integers(0, env.single_action_space.n, size=(64, num_envs))
    for i in range(3):
        env.step(pool[i])
    steps, dt = _timed(lambda i: env.step(pool[i % 64]), seconds)
    copies, cdt = _timed(lambda i: env._raw.observations(), seconds / 3)
    out = {
        "sps": steps * num_envs / dt,
        "step_us": dt / steps * 1e6,
        "copy_us": cdt / copies * 1e6,
        "backend": env.backend,
        "device": env.metadata["device"],
    }
    env.close()
    return out


def envpool_status() -> str | None:
    """None when EnvPool's MyWayHome can be made here, else why not."""
    try:
        import envpool
    except ImportError as e:
        return f"EnvPool is not installed ({e}); pip install envpool to compare"
    if "MyWayHome-v1" not in envpool.list_all_envs():
        return f"EnvPool {envpool.__version__} has no MyWayHome-v1"
    return None


def bench_envpool(num_envs: int, threads: int, seconds: float) -> dict:
    import envpool

    env = envpool.make(
        "MyWayHome-v1",
        env_type="gymnasium",
        num_envs=num_envs,
        batch_size=num_envs,
        num_threads=threads,
        img_height=42,
        img_width=42,
        stack_num=4,
        frame_skip=4,
        use_combined_action=True,
    )
    env.reset()
    rng = np.random.default_rng(0)
    pool = rng.integers(0, env.action_space.n, size=(64, num_envs))
    for i in range(3):
        env.step(pool[i])
    steps, dt = _timed(lambda i: env.step(pool[i % 64]), seconds)
    env.close()
    return {"sps": steps * num_envs / dt, "step_us": dt / steps * 1e6}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gpucur.bench", description=__doc__.split("\n")[0])
    p.add_argument("--env", choices=["maze", "platformer"], default="maze")
    p.add_argument("--num-envs", default="1,64,1024,4096", help="comma-separated batch sizes")
    p.add_argument("--backend", choices=["auto", "cpu", "wgpu"], default="auto")
    p.add_argument("--task", default=None, help="maze task (default: sparse)")
    p.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    p.add_argument("--envpool-max-envs", type=int, default=1024,
                   help="largest EnvPool batch (one ViZDoom process per env)")
    p.add_argument("--no-envpool", action="store_true", help="leave EnvPool out")
    a = p.parse_args(argv)
    sizes = [int(s) for s in a.num_envs.split(",") if s.strip()]
    threads = cpu_threads()
    why_not = "left out (--no-envpool)" if a.no_envpool else envpool_status()
    if a.env != "maze" and why_not is None:
        why_not = "EnvPool has no counterpart of the platformer"
    print(f"gpucur {gpucur.__version__}: {a.env} env, backend {a.backend}, "
          f"{threads} CPU threads, python {sys.version.split()[0]}, {os.cpu_count()} cores seen")
    print("EnvPool: " + (why_not or f"MyWayHome-v1, num_threads={threads}, 42x42, stack 4, "
                                   "frame_skip 4 (its frames are RGB: 12 channels)"))
    head = (f"{'num_envs':>8} {'gpucur steps/s':>15} {'us/step':>10} {'obs copy us':>12} "
            f"{'copy share':>10} {'envpool steps/s':>16} {'gpucur/envpool':>15}")
    print(head)
    for n in sizes:
        g = bench_gpucur(a.env, n, a.backend, a.seconds, a.task)
        ep, ratio = "-", "-"
        if why_not is None and n <= a.envpool_max_envs:
            e = bench_envpool(n, threads, a.seconds)
            ep, ratio = f"{e['sps']:.0f}", f"{g['sps'] / e['sps']:.2f}x"
        elif why_not is None:
            ep = f"skipped>{a.envpool_max_envs}"
        share = g["copy_us"] / g["step_us"]
        print(f"{n:>8} {g['sps']:>15.0f} {g['step_us']:>10.0f} {g['copy_us']:>12.1f} "
              f"{share:>10.1%} {ep:>16} {ratio:>15}")
    print(f"gpucur device: {g['device']}")
    print("obs copy: the one copy from the env's buffer into the array step returns (on wgpu it "
          "includes the device read)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
