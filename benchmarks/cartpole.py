"""CartPole-v0, blind setting: BONN (lambda = 0.5) against R-PG, as in the paper's Table 1.

Each run trains with the hyperparameters of ``benchmarks/hyperparams/{bonn,rpg}.yml`` and is
evaluated on 100 stochastic episodes (the authors' protocol), with the deterministic figures
beside them. Runs are independent processes, ``--workers`` at a time, one torch thread each;
a stopped sweep started again skips the runs already in the CSV.

    python benchmarks/cartpole.py --seeds 5 --workers 2
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from sb3_bonn.benchmark import RunSpec, group, machine_description, run_sweep

RESULTS = Path(__file__).parent / "results"
ENV_ID = "CartPole-v0"
ROWS = [("rpg", None, "reward >= 195 (paper: 200)"),
        ("bonn", 0.5, "reward >= 195 at obs_fraction <= 0.10 (paper: 199.7 at 0.06)")]  # fmt: skip


def mean_std(values: list[float]) -> str:
    return f"{statistics.mean(values):.4g} +- {statistics.pstdev(values):.2g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--timesteps", type=int, help="override the hyperparameter files' n_timesteps")
    parser.add_argument("--out", default=str(RESULTS / "cartpole"), help="prefix of the .csv and .md written")
    args = parser.parse_args()

    specs = [
        RunSpec(ENV_ID, algo, seed, acquisition_cost=cost, timesteps=args.timesteps)
        for seed in range(args.seeds)
        for algo, cost, _ in ROWS
    ]
    out = Path(args.out)
    start = time.perf_counter()
    rows = run_sweep(specs, out.with_suffix(".csv"), workers=args.workers)
    wall = time.perf_counter() - start

    lines = [
        f"CartPole-v0, blind; {args.seeds} seeds, 100 stochastic episodes each, the deterministic policy beside; "
        f"this sweep took {wall:.0f} s for {len(specs)} runs with {args.workers} workers on {machine_description()} "
        "(runs finished by an earlier sweep are not counted).",
        "",
        "| algo | lambda | reward | obs_fraction | det. reward | det. obs_fraction | steps | wall s / run | target |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    by_algo = group(rows, "algo")
    for algo, cost, target in ROWS:
        rs = by_algo.get((algo,), [])
        if not rs:
            continue

        def col(name: str, rs: list[dict[str, str]] = rs) -> list[float]:
            return [float(r[name]) for r in rs]

        lines.append(
            f"| {algo} | {cost if cost is not None else '-'} | {mean_std(col('reward_mean'))} | "
            f"{mean_std(col('obs_fraction'))} | {mean_std(col('det_reward_mean'))} | {mean_std(col('det_obs_fraction'))} | "
            f"{statistics.mean(col('timesteps')):.0f} | {statistics.mean(col('wall_s')):.0f} | {target} |"
        )
    lines += ["", "Per seed (stochastic): " + "; ".join(
        f"{r['algo']} s{r['seed']} {float(r['reward_mean']):.1f} @ {float(r['obs_fraction']):.3f}"
        for r in sorted(rows, key=lambda r: (r["algo"], int(r["seed"])))
    )]  # fmt: skip
    table = "\n".join(lines)
    out.with_suffix(".md").write_text(table + "\n")
    print("\n" + table)


if __name__ == "__main__":
    main()
