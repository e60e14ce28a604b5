#!/usr/bin/env python3
"""Summarise a run's metrics.jsonl in windows of global steps: episode-weighted success rate,
return, length, rooms visited, entropy, intrinsic reward. Usage: summarize.py RUN_DIR [WINDOW]"""
import json, sys

run = sys.argv[1]
window = float(sys.argv[2]) if len(sys.argv) > 2 else 100_000
rows = [json.loads(l) for l in open(f"{run}/metrics.jsonl") if l.strip()]
bins = {}
for r in rows:
    b = int(r["global_step"] // window)
    d = bins.setdefault(b, {"eps": 0, "succ": 0.0, "ret": 0.0, "len": 0.0, "rooms": 0.0, "ent": [], "ri": [], "t": 0})
    n = r.get("charts/episodes") or 0
    if n:
        d["eps"] += n
        d["succ"] += n * (r["charts/success_rate"] or 0)
        d["ret"] += n * (r["charts/episodic_return"] or 0)
        d["len"] += n * (r["charts/episode_length"] or 0)
        d["rooms"] += n * (r.get("charts/rooms_visited") or r.get("charts/distance") or 0)
    d["ent"].append(r["losses/entropy"])
    d["ri"].append(r["charts/intrinsic_reward"])
    d["t"] = r["time"]
print(f"{'steps':>10} {'time_s':>8} {'episodes':>8} {'success':>8} {'return':>7} {'length':>7} {'rooms/dist':>10} {'entropy':>8} {'r_i':>9}")
for b in sorted(bins):
    d = bins[b]
    e = max(d["eps"], 1)
    print(f"{int((b + 1) * window):>10} {d['t']:>8.0f} {d['eps']:>8} {d['succ'] / e:>8.3f} {d['ret'] / e:>7.3f} "
          f"{d['len'] / e:>7.1f} {d['rooms'] / e:>10.2f} {sum(d['ent']) / len(d['ent']):>8.4f} {sum(d['ri']) / len(d['ri']):>9.5f}")
