"""CartPole-v0, blind setting: BONN (lambda = 0.5) against R-PG, as in the paper's Table 1.

Each run trains with the hyperparameters of ``benchmarks/hyperparams/{bonn,rpg}.yml`` and is
evaluated on 100 stochastic episodes (the authors' protocol), with the deterministic figures
beside them. Runs are independent processes, ``--workers`` at a time, one torch thread each.

    python benchmarks/cartpole.py --seeds 5 --workers 2
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

RESULTS = Path(__file__).parent / "results"
ENV_ID = "CartPole-v0"
RUNS = [("rpg", None), ("bonn", 0.5)]
TARGETS = {"bonn": "reward >= 195 at obs_fraction <= 0.10 (paper: 199.7 at 0.06)", "rpg": "reward >= 195 (paper: 200)"}

RUN_ONE = """
import json, sys, time, warnings
warnings.filterwarnings("ignore")
import torch as th
th.set_num_threads(1)
from sb3_bonn import evaluate
from sb3_bonn.cli import train
algo, cost, seed, timesteps = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4])
start = time.perf_counter()
model = train(algo, "{env}", timesteps=timesteps, seed=seed, acquisition_cost=cost)
wall = time.perf_counter() - start
stochastic = evaluate(model, "{env}", n_eval_episodes=100, seed=10_000 + seed)
deterministic = evaluate(model, "{env}", n_eval_episodes=100, deterministic=True, seed=10_000 + seed)
print(json.dumps(dict(timesteps=model.num_timesteps, wall_s=wall, stochastic=stochastic, deterministic=deterministic)))
"""


def run(algo: str, cost: float | None, seed: int, timesteps: int | None) -> dict:
    """Train and evaluate one (algorithm, seed) in a fresh process."""
    out = subprocess.run(
        [sys.executable, "-c", RUN_ONE.format(env=ENV_ID), algo, json.dumps(cost), str(seed), json.dumps(timesteps)],
        capture_output=True,
        text=True,
        check=True,
    )
    return {"algo": algo, "lambda": cost, "seed": seed, **json.loads(out.stdout.strip().splitlines()[-1])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--timesteps", type=int, help="override the hyperparameter files' n_timesteps")
    parser.add_argument("--out", default=str(RESULTS / "cartpole"), help="prefix of the .csv and .md written")
    args = parser.parse_args()

    jobs = [(algo, cost, seed) for seed in range(args.seeds) for algo, cost in RUNS]
    start = time.perf_counter()
    results = []
    with ThreadPoolExecutor(args.workers) as pool:
        futures = [pool.submit(run, algo, cost, seed, args.timesteps) for algo, cost, seed in jobs]
        for i, future in enumerate(futures, 1):
            r = future.result()
            results.append(r)
            s = r["stochastic"]
            print(
                f"[{i}/{len(jobs)}] {r['algo']} seed {r['seed']}: reward {s['reward_mean']:.1f} "
                f"obs {s['obs_fraction']:.3f} ({r['timesteps']} steps, {r['wall_s']:.0f} s)",
                flush=True,
            )
    wall = time.perf_counter() - start

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.with_suffix(".csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["env", "algo", "lambda", "seed", "reward_mean", "reward_std", "obs_fraction",
                         "det_reward_mean", "det_obs_fraction", "timesteps", "wall_s"])  # fmt: skip
        for r in results:
            s, d = r["stochastic"], r["deterministic"]
            row = [ENV_ID, r["algo"], r["lambda"], r["seed"], s["reward_mean"], s["reward_std"], s["obs_fraction"]]
            writer.writerow([*row, d["reward_mean"], d["obs_fraction"], r["timesteps"], round(r["wall_s"], 1)])

    def mean_std(values: list[float]) -> str:
        return f"{statistics.mean(values):.3g} +- {statistics.pstdev(values):.2g}"

    lines = [
        f"CartPole-v0, blind; {args.seeds} seeds, 100 stochastic episodes each (deterministic in brackets); "
        f"total wall time {wall:.0f} s with {args.workers} workers on {platform.machine()} "
        f"({platform.processor() or 'cpu'}).",
        "",
        "| algo | lambda | reward | obs_fraction | det. reward | det. obs_fraction | steps | wall s / run | target |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for algo, cost in RUNS:
        rs = [r for r in results if r["algo"] == algo]
        col = {k: [r["stochastic"][k] for r in rs] for k in ("reward_mean", "obs_fraction")}
        det = {k: [r["deterministic"][k] for r in rs] for k in ("reward_mean", "obs_fraction")}
        lines.append(
            f"| {algo} | {cost if cost is not None else '-'} | {mean_std(col['reward_mean'])} | "
            f"{mean_std(col['obs_fraction'])} | {mean_std(det['reward_mean'])} | {mean_std(det['obs_fraction'])} | "
            f"{statistics.mean(r['timesteps'] for r in rs):.0f} | {statistics.mean(r['wall_s'] for r in rs):.0f} | "
            f"{TARGETS[algo]} |"
        )
    lines.append("")
    lines.append("Per seed (stochastic): " + "; ".join(
        f"{r['algo']} s{r['seed']} {r['stochastic']['reward_mean']:.1f} @ {r['stochastic']['obs_fraction']:.3f}"
        for r in sorted(results, key=lambda r: (r["algo"], r["seed"]))
    ))  # fmt: skip
    table = "\n".join(lines)
    out.with_suffix(".md").write_text(table + "\n")
    print("\n" + table)


if __name__ == "__main__":
    main()
