"""An Optuna study of BONN through rl-zoo3, and its best trial against the file's settings.

CartPole-v0 blind, lambda 0.5 by default. Three steps, each rl-zoo3's own command:

1. ``--workers`` processes of ``sb3-bonn zoo train -optimize`` share one journal file until the
   study holds ``--trials`` trials; each trial trains ``--trial-steps`` steps on the batched
   environments (``-params n_envs:N``) and is worth the budgeted return of its last evaluation
   (``--eval-episodes`` deterministic episodes, task reward minus lambda times acquisitions).
2. The best trial (``--trial-id``, its ``--trial-steps``) and the hyperparameter file's settings
   (their own budget) train again on seeds ``0 .. --seeds - 1``, two runs at a time, one core
   each, in the order best trial then file for each seed: every run shares the machine with one
   other (the shorter best-trial run of a seed ends first, and the next seed's starts beside the
   file's), so that their walls are measured under the same load.
3. Each trained model is evaluated as every row of the benchmarks is: 100 stochastic episodes on
   seed ``10000 + seed``, the deterministic policy beside (``sb3_bonn.evaluate``).

The trials' table and the comparison go to ``results/zoo_study.md`` (the models and the zoo's logs
under ``--logs``). A study whose journal already holds trials goes on from them.

    python benchmarks/zoo_study.py                          # 20 trials of 5 M steps, 3 seeds
    python benchmarks/zoo_study.py --trials 2 --trial-steps 20000 --file-steps 20000 --seeds 1 \
        --logs /tmp/zs --out /tmp/zs/zs.md                  # a smoke run
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import optuna

from sb3_bonn import BONN, evaluate
from sb3_bonn.benchmarks.runs import EVAL_EPISODES, machine_description, mean_std
from sb3_bonn.common.evaluation import evaluation_seed
from sb3_bonn.common.output import write_text

RESULTS = Path(__file__).parent / "results"
ZOO = [sys.executable, "-m", "sb3_bonn.cli", "zoo", "train"]


def zoo_train(args: argparse.Namespace, extra: list[str], log: Path, file: bool = False) -> float:
    """
    One ``sb3-bonn zoo train`` process, its output in ``log``; its wall time.

    :param args: the script's arguments.
    :param extra: the command's own flags.
    :param log: where its output goes.
    :param file: the file's settings (its own ``n_envs``), not a trial's.
    """
    params = [f"acquisition_cost:{args.acquisition_cost}"] + ([] if file else [f"n_envs:{args.n_envs}"])
    command = [*ZOO, "--algo", "bonn", "--env", args.env, "--num-threads", "1", "--verbose", "0", *extra,
               "-params", *params]  # fmt: skip
    log.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with log.open("w") as out:
        code = subprocess.call(command, stdout=out, stderr=subprocess.STDOUT, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    if code:
        raise RuntimeError(f"{' '.join(command)} failed ({code}): see {log}")
    return time.perf_counter() - start


def storage(path: Path) -> optuna.storages.BaseStorage:
    """The study's journal file as Optuna opens it.

    :param path: the ``.log`` file.
    """
    return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))


def run_study(args: argparse.Namespace, journal: Path) -> optuna.Study:
    """
    Step 1: the workers on one journal, until the study holds ``args.trials`` trials.

    :param args: the script's arguments.
    :param journal: the study's journal file.
    """
    flags = ["-optimize", "--max-total-trials", str(args.trials), "--storage", str(journal), "--study-name", args.study,
             "-n", str(args.trial_steps), "--n-evaluations", "4", "--eval-episodes", str(args.eval_episodes),
             "--n-startup-trials", "6", "--no-optim-plots", "-f", str(args.logs / "tune")]  # fmt: skip
    with ThreadPoolExecutor(args.workers) as pool:
        list(pool.map(lambda w: zoo_train(args, [*flags, "--seed", str(w + 1)], args.logs / f"worker{w + 1}.txt"),
                      range(args.workers)))  # fmt: skip
    return optuna.load_study(study_name=args.study, storage=storage(journal))


def retrain(args: argparse.Namespace, journal: Path, best: int) -> list[dict[str, Any]]:
    """
    Steps 2 and 3: the best trial and the file's settings on each seed, two runs at a time, evaluated.

    :param args: the script's arguments.
    :param journal: the study's journal file.
    :param best: the best trial's number.
    """
    runs = [(label, seed) for seed in range(args.seeds) for label in ("best trial", "file")]

    def one(run: tuple[str, int]) -> dict[str, Any]:
        label, seed = run
        folder = args.logs / "retrain" / f"{label.replace(' ', '_')}_{seed}"
        extra = ["--eval-freq", "-1", "--seed", str(seed), "-f", str(folder)]
        if label == "best trial":
            extra += ["--storage", str(journal), "--study-name", args.study, "--trial-id", str(best)]
            extra += ["-n", str(args.trial_steps)]
        elif args.file_steps is not None:
            extra += ["-n", str(args.file_steps)]
        wall = zoo_train(args, extra, folder / "train.txt", file=label == "file")
        model = BONN.load(next(folder.glob(f"bonn/{args.env}_*/{args.env}.zip")))
        stochastic, deterministic = (
            evaluate(model, args.env, n_eval_episodes=EVAL_EPISODES, deterministic=d, seed=evaluation_seed(seed))
            for d in (False, True)
        )
        return {"label": label, "seed": seed, "wall_s": wall, "steps": model.num_timesteps,
                "reward": stochastic["reward_mean"], "obs": stochastic["obs_fraction"],
                "det_reward": deterministic["reward_mean"], "det_obs": deterministic["obs_fraction"]}  # fmt: skip

    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(one, runs))


def report(args: argparse.Namespace, study: optuna.Study, rows: list[dict[str, Any]], wall_s: float) -> str:
    """
    The trials and the comparison as Markdown.

    :param args: the script's arguments.
    :param study: the finished study.
    :param rows: the retrained runs (:func:`retrain`).
    :param wall_s: the script's wall time.
    """
    lines = [
        f"# An Optuna study of BONN on {args.env}, blind, λ {args.acquisition_cost}, through rl-zoo3",
        "",
        f"Command: `python benchmarks/zoo_study.py --trials {args.trials} --trial-steps {args.trial_steps} "
        f"--n-envs {args.n_envs} --seeds {args.seeds}`; {wall_s:.0f} s in all on {machine_description()}. "
        "A trial's value is the budgeted return of its last evaluation "
        f"({args.eval_episodes} deterministic episodes).",
        "",
        "| trial | state | value | task reward | obs | parameters |",
        "|---|---|---|---|---|---|",
    ]
    for t in study.trials:
        attrs = t.user_attrs
        value = "-" if t.value is None else f"{t.value:.1f}"
        task = f"{attrs['task_reward']:.1f}" if "task_reward" in attrs else "-"
        obs = f"{attrs['obs_fraction']:.3f}" if "obs_fraction" in attrs else "-"
        params = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(t.params.items()))
        lines.append(f"| {t.number} | {t.state.name.lower()} | {value} | {task} | {obs} | {params} |")
    lines += [
        "",
        f"Retrained on seeds 0-{args.seeds - 1}, two runs at a time; {EVAL_EPISODES} stochastic "
        "episodes on seed 10000 + seed, the deterministic policy beside; mean ± std over seeds.",
        "",
        "| settings | steps | reward | obs | det. reward | det. obs | wall s (each seed) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label in ("best trial", "file"):
        rs = [r for r in rows if r["label"] == label]
        cells = " | ".join(mean_std([r[k] for r in rs]) for k in ("reward", "obs", "det_reward", "det_obs"))
        walls = ", ".join(f"{r['wall_s']:.0f}" for r in rs)
        lines.append(f"| {label} | {rs[0]['steps']:,} | {cells} | {walls} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="CartPole-v0")
    parser.add_argument("--acquisition-cost", type=float, default=0.5)
    parser.add_argument("--trials", type=int, default=20, help="trials the study ends with (default: 20)")
    parser.add_argument("--trial-steps", type=int, default=5_000_000, help="training steps of a trial (default: 5 M)")
    parser.add_argument("--file-steps", type=int, help="training steps of the file's settings (default: the file's)")
    parser.add_argument("--n-envs", type=int, default=128, help="batched environments of a trial (default: 128)")
    parser.add_argument("--eval-episodes", type=int, default=50, help="episodes of a trial's evaluation (default: 50)")
    parser.add_argument("--workers", type=int, default=2, help="processes sharing the study (default: 2)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds of the retraining (default: 3)")
    parser.add_argument("--study", default="bonn-cartpole-blind", help="the study's name in the journal")
    parser.add_argument("--logs", type=Path, default=Path("logs/zoo_study"), help="the journal, the zoo's logs and models")
    parser.add_argument("--out", type=Path, default=RESULTS / "zoo_study.md")
    args = parser.parse_args()
    for name in ("trials", "trial_steps", "file_steps", "n_envs", "eval_episodes", "workers", "seeds"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")

    start = time.perf_counter()
    journal = args.logs / "study.log"
    study = run_study(args, journal)
    best = study.best_trial.number
    print(f"best trial {best}: {study.best_value:.2f} {study.best_trial.params}", flush=True)
    rows = retrain(args, journal, best)
    table = report(args, study, rows, time.perf_counter() - start)
    write_text(args.out, table + "\n")
    print("\n" + table)


if __name__ == "__main__":
    main()
