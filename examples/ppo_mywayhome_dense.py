"""PPO (PyTorch) on gpucur/MyWayHome-Dense-v0 for a few minutes; prints the success rate.

One file in the style of CleanRL: the whole agent is below. Needs `pip install . torch` (the
gpucur package from this repo, and PyTorch). The env batch steps in one call, on a hardware
GPU if there is one, else on the CPU twin.

    python examples/ppo_mywayhome_dense.py --minutes 5 --num-envs 64
"""

import argparse
import collections
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn

import gpucur  # noqa: F401  (registers the gpucur/ ids)


def parse_args():
    p = argparse.ArgumentParser()
    p.add_argument("--env-id", default="gpucur/MyWayHome-Dense-v0")
    p.add_argument("--minutes", type=float, default=5.0, help="wall-clock training budget")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--num-steps", type=int, default=32, help="rollout length per env")
    p.add_argument("--lr", type=float, default=2.5e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--minibatches", type=int, default=4)
    p.add_argument("--clip", type=float, default=0.1)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--backend", default="auto")
    p.add_argument("--seed", type=int, default=1)
    return p.parse_args()


def layer(m, std=np.sqrt(2), bias=0.0):
    nn.init.orthogonal_(m.weight, std)
    nn.init.constant_(m.bias, bias)
    return m


class Agent(nn.Module):
    """The ICM paper's encoder (4 conv layers of 32 3x3 filters, stride 2, ELU) with
    policy and value heads on a 256-unit layer (no LSTM)."""

    def __init__(self, num_actions):
        super().__init__()
        convs = []
        for c_in in (4, 32, 32, 32):
            convs += [layer(nn.Conv2d(c_in, 32, 3, stride=2, padding=1)), nn.ELU()]
        self.body = nn.Sequential(*convs, nn.Flatten(), layer(nn.Linear(32 * 3 * 3, 256)), nn.ReLU())
        self.pi = layer(nn.Linear(256, num_actions), std=0.01)
        self.v = layer(nn.Linear(256, 1), std=1.0)

    def value(self, x):
        return self.v(self.body(x / 255.0)).squeeze(-1)

    def act(self, x, action=None):
        h = self.body(x / 255.0)
        dist = torch.distributions.Categorical(logits=self.pi(h))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.v(h).squeeze(-1)


def main():
    args = parse_args()
    torch.manual_seed(args.seed)
    envs = gym.make_vec(args.env_id, num_envs=args.num_envs, vectorization_mode="vector_entry_point",
                        backend=args.backend, seed=args.seed)
    n, t_len = args.num_envs, args.num_steps
    agent = Agent(envs.single_action_space.n)
    opt = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    obs_buf = torch.zeros((t_len, n) + envs.single_observation_space.shape, dtype=torch.uint8)
    act_buf, logp_buf, rew_buf, done_buf, val_buf = (torch.zeros(t_len, n) for _ in range(5))
    recent = collections.deque(maxlen=200)  # success of the last finished episodes
    obs, _ = envs.reset(seed=args.seed)
    obs, done = torch.from_numpy(obs), torch.zeros(n)
    start, steps, last_print = time.time(), 0, 0.0
    while time.time() - start < args.minutes * 60:
        for t in range(t_len):
            obs_buf[t], done_buf[t] = obs, done
            with torch.no_grad():
                a, logp, _, v = agent.act(obs.float())
            act_buf[t], logp_buf[t], val_buf[t] = a, logp, v
            o, r, term, trunc, infos = envs.step(a.numpy())
            rew_buf[t] = torch.from_numpy(r)
            obs, done = torch.from_numpy(o), torch.from_numpy((term | trunc).astype(np.float32))
            if "final_info" in infos:
                fin = infos["final_info"]
                recent.extend(fin["success"][fin["_success"]].tolist())
        steps += n * t_len
        # Generalised advantage estimation. With same-step autoreset, `obs` after a done is the
        # next episode's, so the bootstrap is cut at every done (truncation treated as an end).
        with torch.no_grad():
            next_v = agent.value(obs.float())
            adv = torch.zeros(t_len, n)
            gae = torch.zeros(n)
            for t in reversed(range(t_len)):
                nd = 1.0 - (done if t == t_len - 1 else done_buf[t + 1])
                nv = next_v if t == t_len - 1 else val_buf[t + 1]
                delta = rew_buf[t] + args.gamma * nv * nd - val_buf[t]
                gae = delta + args.gamma * args.gae_lambda * nd * gae
                adv[t] = gae
            ret = adv + val_buf
        b_obs = obs_buf.reshape((-1,) + envs.single_observation_space.shape)
        b_act, b_logp, b_adv, b_ret = (x.reshape(-1) for x in (act_buf, logp_buf, adv, ret))
        batch = n * t_len
        mb = batch // args.minibatches
        for _ in range(args.epochs):
            perm = torch.randperm(batch)
            for i in range(0, batch, mb):
                idx = perm[i:i + mb]
                _, logp, ent, v = agent.act(b_obs[idx].float(), b_act[idx].long())
                ratio = (logp - b_logp[idx]).exp()
                a_n = (b_adv[idx] - b_adv[idx].mean()) / (b_adv[idx].std() + 1e-8)
                pg = torch.max(-a_n * ratio, -a_n * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
                loss = pg + args.vf_coef * 0.5 * ((v - b_ret[idx]) ** 2).mean() - args.ent_coef * ent.mean()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                opt.step()
        if time.time() - last_print > 30:
            last_print = time.time()
            rate = np.mean(recent) if recent else float("nan")
            print(f"{steps:>9} steps  {steps / (last_print - start):7.0f} steps/s  "
                  f"success (last {len(recent)} episodes) {rate:.2f}", flush=True)
    rate = np.mean(recent) if recent else float("nan")
    print(f"done: {steps} steps in {time.time() - start:.0f}s; success rate of the last "
          f"{len(recent)} episodes: {rate:.2f}")
    envs.close()


if __name__ == "__main__":
    main()
