"""The wall time of the whole Table 1 (its peers and controls, 5 seeds), projected from measured rates.

Every kind of run of ``sb3-bonn benchmark table1`` (each row's R-PG, BONN at each lambda,
RecurrentPPO beside them, and BONN's two control gates at BONN's rate) is built with the
hyperparameter files' settings, as the sweep builds it, and trained for ``--probe`` steps after
``--warmup`` steps; its training steps/s over the probe, times the file's ``n_timesteps``, is its
projected training wall per run. The seeds of all kinds are then scheduled on ``--workers``
workers, longest first, as the sweep's progress line schedules them (:func:`time_left`). The
evaluation of each run (2 x 100 episodes) is not in the projection.

A probe early in training sees the episodes of an untrained policy: on CartPole they are short
and end often, on the rooms and the maze they are long. The rate of a whole run differs from the
probe's (on CartPole λ 0.5 the probe gives 211 s a run, a whole run takes 144 s alone).
RecurrentPPO, which the fast path does not touch, takes the mean wall of its kind's finished runs
in ``--walls`` (a Table 1 results file) where there are some, and is probed otherwise.

    python benchmarks/table1_projection.py --seeds 5 --workers 2
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch as th

from sb3_bonn.benchmarks.runs import RunSpec, group, machine_description, read_results, time_left
from sb3_bonn.benchmarks.table1 import CONTROLS, table1_rows, table1_specs
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_json
from sb3_bonn.zoo import build

RESULTS = Path(__file__).parent / "results"
CONTROL_RATE = 0.1  # the controls' rate in a probe: the cost of a step hardly depends on it


def kinds() -> list[RunSpec]:
    """One run (seed 0) of every kind of Table 1: the learned runs and BONN's controls."""
    specs = table1_specs(table1_rows(), seeds=1)
    controls = [
        RunSpec(s.env, "bonn", 0, acquisition_cost=s.acquisition_cost, epsilon=s.epsilon, gate=gate, gate_rate=CONTROL_RATE)
        for s in specs
        if s.algo == "bonn"
        for gate in CONTROLS
    ]
    return specs + controls


def probe(spec: RunSpec, warmup: int, steps: int) -> dict[str, float | str]:
    """
    The steps/s of ``spec`` over ``steps`` steps after ``warmup`` steps, and its projected wall.

    :param spec: the run.
    :param warmup: steps trained before the clock starts.
    :param steps: steps timed.
    """
    model, n_timesteps = build(**spec.model_kwargs())
    model.learn(warmup)
    start, before = time.perf_counter(), model.num_timesteps
    model.learn(steps, reset_num_timesteps=False)
    rate = (model.num_timesteps - before) / (time.perf_counter() - start)
    return {"run": spec.run_name, "n_timesteps": n_timesteps, "steps_per_s": rate, "projected_wall_s": n_timesteps / rate}


def measured_walls(path: Path) -> dict[tuple[str, str], float]:
    """
    The mean wall of the finished RecurrentPPO runs of each ``(env, epsilon)`` in a results file.

    :param path: a Table 1 results file (no file: none).
    """
    rows = [r for r in read_results(path) if r["algo"] == "recurrent_ppo"]
    return {
        (env, eps): sum(float(r["wall_s"]) for r in rs) / len(rs) for (env, eps), rs in group(rows, "env", "epsilon").items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=count(1), default=5)
    parser.add_argument("--workers", type=count(1), default=2)
    parser.add_argument("--warmup", type=step_count, default=20_000)
    parser.add_argument("--probe", type=step_count, default=100_000)
    parser.add_argument("--out", default=str(RESULTS / "table1_projection.json"))
    parser.add_argument(
        "--walls", default=str(RESULTS / "table1.csv"), help="finished runs whose RecurrentPPO walls are taken"
    )
    args = parser.parse_args()
    th.set_num_threads(1)
    start = time.perf_counter()
    rows = []
    walls = measured_walls(Path(args.walls))
    for spec in kinds():
        known = walls.get((spec.env, str(spec.epsilon))) if spec.algo == "recurrent_ppo" else None
        if known is not None:
            rows.append({"run": spec.run_name, "projected_wall_s": known, "from": args.walls})
            print(f"{spec.run_name}: {known:,.0f} s a run, measured whole ({args.walls})", flush=True)
            continue
        row = probe(spec, args.warmup, args.probe)
        rows.append(row)
        print(f"{row['run']}: {row['steps_per_s']:,.0f} steps/s, {row['projected_wall_s']:,.0f} s a run", flush=True)
    runs = sorted((float(r["projected_wall_s"]) for r in rows for _ in range(args.seeds)), reverse=True)
    total = time_left([], runs, args.workers)
    summary = {
        "seeds": args.seeds, "workers": args.workers, "warmup": args.warmup, "probe": args.probe,
        "kinds": rows, "runs": len(runs), "projected_hours": total / 3600,
        "probe_wall_s": time.perf_counter() - start, "machine": machine_description(),
    }  # fmt: skip
    write_json(args.out, summary)
    print(f"{len(runs)} runs on {args.workers} workers: {total / 3600:.1f} h projected ({summary['machine']})")


if __name__ == "__main__":
    main()
