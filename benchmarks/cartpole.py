"""CartPole-v0, blind setting: BONN (lambda = 0.5) against R-PG, as in the paper's Table 1.

Each run trains with the hyperparameters of ``benchmarks/hyperparams/{bonn,rpg}.yml`` and is
evaluated on 100 stochastic episodes (the authors' protocol), with the deterministic figures
beside them. Each run is a Ray Tune trial of one CPU and one torch thread, on a local Ray of
``--workers`` CPUs or on the cluster at ``--address``; a stopped sweep started again goes on
from Ray's state, training only the runs not finished.

    python benchmarks/cartpole.py --seeds 5 --workers 2
    python benchmarks/cartpole.py --seeds 1 --bonn-timesteps 6000000   # make demo
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sb3_bonn.benchmarks.runs import RunSpec, group, read_results
from sb3_bonn.benchmarks.sweep import run_sweep
from sb3_bonn.benchmarks.table1 import table1_report
from sb3_bonn.cli import add_script_sweep_flags, step_count
from sb3_bonn.common.output import write_text

RESULTS = Path(__file__).parent / "results"
ENV_ID = "CartPole-v0"
# The first target of the project, looser than the paper's row: reward and obs (None: any).
TARGETS = {("rpg", ""): (195.0, None), ("bonn", "0.5"): (195.0, 0.10)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_script_sweep_flags(parser, seeds=5, out=str(RESULTS / "cartpole"))
    parser.add_argument("--bonn-timesteps", type=step_count, help="override BONN's n_timesteps only (make demo's shorter run)")
    args = parser.parse_args()

    specs = [
        RunSpec(
            ENV_ID,
            algo,
            seed,
            acquisition_cost=float(cost) if cost else None,
            timesteps=args.bonn_timesteps if algo == "bonn" and args.bonn_timesteps else args.timesteps,
        )
        for seed in range(args.seeds)
        for algo, cost in TARGETS
    ]
    out = Path(args.out)
    before = len(read_results(out.with_suffix(".csv")))
    start = time.perf_counter()
    rows = run_sweep(specs, out.with_suffix(".csv"), workers=args.workers, address=args.address)
    ran = len(read_results(out.with_suffix(".csv"))) - before
    lines = [table1_report(rows, time.perf_counter() - start, ran), "Against the first target:", ""]
    for (algo, cost), rs in group(rows, "algo", "lambda").items():
        reward = sum(float(r["reward_mean"]) for r in rs) / len(rs)
        obs = sum(float(r["obs_fraction"]) for r in rs) / len(rs)
        min_reward, max_obs = TARGETS[(algo, cost)]
        met = reward >= min_reward and (max_obs is None or obs <= max_obs)
        target = f"reward >= {min_reward}" + (f" at obs <= {max_obs}" if max_obs is not None else "")
        lines.append(f"- {algo} {cost or '-'}: {reward:.1f} at {obs:.3f} ({target}): {'met' if met else 'not met'}")
    lines += ["", "Per seed (stochastic): " + "; ".join(
        f"{r['algo']} s{r['seed']} {float(r['reward_mean']):.1f} @ {float(r['obs_fraction']):.3f}"
        for r in sorted(rows, key=lambda r: (r["algo"], int(r["seed"])))
    )]  # fmt: skip
    table = "\n".join(lines)
    write_text(out.with_suffix(".md"), table + "\n")
    print("\n" + table)


if __name__ == "__main__":
    main()
