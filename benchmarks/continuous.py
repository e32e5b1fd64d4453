"""Continuous actions, blind setting: BONN against R-PG and SB3's PPO on the full observation.

Pendulum-v1 and LunarLanderContinuous-v3, whose actions are a bounded ``Box``: BONN's actor is a
diagonal Gaussian and its joint action the ``Box`` of ``(sigma, a)`` (README, "Continuous
actions"). BONN sees only its previous action for free (``x``) and pays lambda for the
observation (``y``); R-PG and PPO (rl-zoo3's settings, ``benchmarks/hyperparams/ppo.yml``) see the
whole observation at every step. Each run trains with the hyperparameters of
``benchmarks/hyperparams/{bonn,rpg,ppo}.yml`` (their ``n_timesteps``, or ``--timesteps``) and is
evaluated on 100 stochastic episodes (the authors' protocol), the deterministic policy beside.
Each run is a Ray Tune trial of one CPU and one torch thread; a stopped sweep started again
trains only the runs not finished, and the ones in the results file are not trained again.

    python benchmarks/continuous.py --seeds 1 --workers 2
    python benchmarks/continuous.py --local --workers 6 --timesteps 20000   # no Ray
    python benchmarks/continuous.py --envs Pendulum-v1 --algos bonn rpg --timesteps 200000
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from sb3_bonn.benchmarks.runs import (
    EVAL_EPISODES,
    RunSpec,
    append_row,
    execute,
    group,
    mean_std,
    read_results,
    with_settings,
)
from sb3_bonn.benchmarks.sweep import run_sweep
from sb3_bonn.cli import add_script_sweep_flags
from sb3_bonn.common.output import write_text

RESULTS = Path(__file__).parent / "results"
# lambda of BONN on each environment: about one step's reward, as the paper's choices.
ENVS = {"Pendulum-v1": 0.5, "LunarLanderContinuous-v3": 0.5}
ALGOS = ("bonn", "rpg", "ppo")


def specs_of(envs: list[str], algos: list[str], seeds: int, timesteps: int | None) -> list[RunSpec]:
    """
    The runs: every algorithm on every environment and seed, BONN blind at its lambda.

    :param envs: environment ids among :data:`ENVS`.
    :param algos: among :data:`ALGOS`.
    :param seeds: seeds 0 .. ``seeds - 1``.
    :param timesteps: training steps of every run (``None``: the hyperparameter files').
    """
    return [
        RunSpec(env, algo, seed, acquisition_cost=ENVS[env] if algo == "bonn" else None, timesteps=timesteps)
        for env in envs
        for algo in algos
        for seed in range(seeds)
    ]


def report(rows: list[dict[str, str]], wall_s: float, ran: int) -> str:
    """
    The measured table as Markdown: mean ± std over seeds of each setting.

    :param rows: the results file's rows of the runs.
    :param wall_s: the sweep's wall time.
    :param ran: the runs it trained (the others were in the file).
    """
    lines = [
        "# Continuous actions, blind",
        "",
        f"{EVAL_EPISODES} stochastic evaluation episodes per run, the deterministic policy beside; mean ± std over "
        "seeds. Reward is the task reward, without the acquisition cost; obs is acquisitions / steps (1 for the "
        "peers, which observe everything).",
        "",
        "| env | algo | λ | seeds | reward | obs | det. reward | det. obs | steps | wall s/run |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (env, algo, cost), rs in group(rows, "env", "algo", "lambda").items():
        values = {k: [float(r[k]) for r in rs] for k in ("reward_mean", "obs_fraction", "det_reward_mean",
                                                           "det_obs_fraction", "timesteps", "wall_s")}  # fmt: skip
        lines.append(
            f"| {env} | {algo} | {cost or '-'} | {len(rs)} | "
            + " | ".join(mean_std(values[k]) for k in ("reward_mean", "obs_fraction", "det_reward_mean", "det_obs_fraction"))
            + f" | {sum(values['timesteps']) / len(rs):.0f} | {sum(values['wall_s']) / len(rs):.0f} |"
        )
    machine = rows[0]["machine"] if rows else "-"
    lines += ["", f"Sweep wall time {wall_s:.0f} s for {ran} runs trained, on {machine}."]
    return "\n".join(lines)


def run_local(specs: list[RunSpec], results: Path, workers: int) -> list[dict[str, str]]:
    """
    The runs not yet in ``results`` in a pool of ``workers`` processes on this machine, without
    Ray (for a machine too busy for Ray's processes to start in time), each row appended as its
    run ends; the same runs, training and evaluation as the sweep's (:func:`~sb3_bonn.benchmarks.runs.execute`).

    :param specs: the runs.
    :param results: the CSV file of finished runs.
    :param workers: the processes.
    :return: the rows of every spec.
    """
    specs = [with_settings(s) for s in specs]
    done = {r["key"] for r in read_results(results)}
    todo = [s for s in specs if s.key not in done]
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in as_completed([pool.submit(execute, spec) for spec in todo]):
            append_row(results, future.result())
    keys = {s.key for s in specs}
    return [r for r in read_results(results) if r["key"] in keys]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", choices=list(ENVS), default=list(ENVS))
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    add_script_sweep_flags(parser, seeds=1, out=str(RESULTS / "continuous"))
    parser.add_argument("--local", action="store_true", help="a pool of --workers processes here instead of Ray")
    args = parser.parse_args()

    specs = specs_of(args.envs, args.algos, args.seeds, args.timesteps)
    out = Path(args.out)
    before = len(read_results(out.with_suffix(".csv")))
    start = time.perf_counter()
    if args.local:
        rows = run_local(specs, out.with_suffix(".csv"), args.workers)
    else:
        rows = run_sweep(specs, out.with_suffix(".csv"), workers=args.workers, address=args.address)
    ran = len(read_results(out.with_suffix(".csv"))) - before
    table = report(rows, time.perf_counter() - start, ran)
    write_text(out.with_suffix(".md"), table + "\n")
    print("\n" + table)


if __name__ == "__main__":
    main()
