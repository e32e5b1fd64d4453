"""Write the generated tables of README.md and benchmarks/README.md from the results files.

Each table sits between two markers, ``<!-- report:NAME -->`` and ``<!-- /report:NAME -->``;
the text around them is written by hand. Rerun this after a sweep adds lines to a results file:

    python benchmarks/report.py          # rewrite the tables in place
    python benchmarks/report.py --check  # exit 1 if a committed table differs from the files
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_bonn.benchmarks.pareto import PAPER_PARETO, undominated
from sb3_bonn.benchmarks.runs import group, read_results
from sb3_bonn.benchmarks.table1 import CONTROLS, PAPER_TABLE1, current_room_limit, table1_verdict
from sb3_bonn.common.output import write_text

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PAGES = (ROOT / "README.md", ROOT / "benchmarks" / "README.md")
SHORT = {"CartPole-v0": "CartPole", "Rooms3x3-v0": "Rooms3x3", "LunarLander-v3": "LunarLander"}
Row = dict[str, str]


def number(reward: float) -> str:
    """
    A reward with the digits that tell rows apart: one decimal from 100 up, two below.

    :param reward: the reward.
    """
    return f"{reward:.1f}" if abs(reward) >= 100 else f"{reward:.2f}"


def spread(values: Sequence[float], percent: bool = False) -> str:
    """
    ``mean ± std`` over seeds (the population std, as results/table1.md gives it).

    :param values: one value per seed.
    :param percent: write fractions as percentages.
    """
    scale, unit = (100.0, "%") if percent else (1.0, "")
    mean, std = statistics.fmean(values) * scale, statistics.pstdev(values) * scale
    if percent:
        return f"{mean:.1f} ± {std:.1f}{unit}"
    return f"{number(mean)} ± {std:.2g}"


def at(reward: float, obs: float, paper: bool = False) -> str:
    """
    A reward at a share of steps observed, the paper's way of writing a point; R-PG's reward alone.

    :param reward: the task reward.
    :param obs: acquisitions / steps, a fraction.
    :param paper: a figure of the paper, given to the whole percent.
    """
    if obs == 1.0:
        return f"{reward:g}" if paper else number(reward)
    return f"{reward:g} at {obs:.0%}" if paper else f"{number(reward)} at {100 * obs:.1f}%"


def cost(row: Row) -> float | None:
    """
    A results row's lambda (``None`` for the peers without one).

    :param row: a line of a results file.
    """
    return float(row["lambda"]) if row["lambda"] else None


def rows_of(results: Sequence[Row], env: str, epsilon: float, algo: str, lam: float | None) -> list[Row]:
    """
    The runs of one cell of Table 1 on the files' budgets.

    :param results: the lines of results/table1.csv.
    :param env: the environment id.
    :param epsilon: the action noise.
    :param algo: the results file's algorithm name.
    :param lam: lambda (``None`` for R-PG and RecurrentPPO).
    """
    return [r for r in results if r["env"] == env and float(r["epsilon"]) == epsilon and r["algo"] == algo
            and cost(r) == lam and json.loads(r["key"])["timesteps"] is None]  # fmt: skip


def mean(rs: Sequence[Row], field: str) -> float:
    """
    The mean of a column over runs.

    :param rs: lines of a results file.
    :param field: the column.
    """
    return statistics.fmean(float(r[field]) for r in rs)


def criterion(env: str, epsilon: float, algo: str, lam: float | None) -> tuple[str, float]:
    """
    What a Table 1 row must reach (:func:`sb3_bonn.benchmark.table1_verdict`), in words, and the
    reward it must reach.

    :param env: the environment id.
    :param epsilon: the action noise.
    :param algo: ``"bonn"`` or ``"rpg"``.
    :param lam: lambda (BONN).
    """
    reward, obs = PAPER_TABLE1[(env, epsilon, algo, lam)]
    if algo == "bonn":
        return f"≥ {reward:g} at ≤ {obs:.0%}", reward
    limit = current_room_limit(env, epsilon)
    if limit is not None:
        return f"≥ {limit - 1:.2f}: within 1 of the current-room limit {limit:.2f}", limit - 1
    return f"≥ {reward - 0.02 * abs(reward):.1f}: within 2% of the paper", reward - 0.02 * abs(reward)


def verdict(env: str, epsilon: float, algo: str, lam: float | None, rs: Sequence[Row]) -> str:
    """
    ``yes``, or ``no`` with by how much, for a BONN or R-PG row of Table 1.

    :param env: the environment id.
    :param epsilon: the action noise.
    :param algo: ``"bonn"`` or ``"rpg"``.
    :param lam: lambda (BONN).
    :param rs: the row's runs.
    """
    reward, obs = mean(rs, "reward_mean"), mean(rs, "obs_fraction")
    if table1_verdict(env, epsilon, algo, lam, reward, obs) == "yes":
        return "**yes**"
    _, needed = criterion(env, epsilon, algo, lam)
    short = [f"{needed - reward:.2f} under {needed:.5g}"] if reward < needed else []
    paper_obs = PAPER_TABLE1[(env, epsilon, algo, lam)][1]
    if algo == "bonn" and obs > paper_obs:
        short.append(f"obs {100 * (obs - paper_obs):.1f} points over")
    return "no: " + ", ".join(short)


def command(env: str, epsilon: float, algo: str) -> str:
    """
    The sweep that trains a row's runs (5 seeds, its controls with BONN).

    :param env: the environment id.
    :param epsilon: the action noise.
    :param algo: the learned algorithm.
    """
    return f"`sb3-bonn benchmark table1 --rows {env}:{epsilon:g} --algos {algo}`"


def paper_rows(algo: str) -> list[tuple[str, float, float | None]]:
    """
    The paper's Table 1 cells of one algorithm, in the paper's order.

    :param algo: ``"bonn"`` or ``"rpg"``.
    """
    return [(env, eps, lam) for env, eps, a, lam in PAPER_TABLE1 if a == algo]


def name(env: str, epsilon: float, lam: float | None = None) -> str:
    """
    A row's short name: ``CartPole ε 0.25, λ 1``.

    :param env: the environment id.
    :param epsilon: the action noise.
    :param lam: lambda (BONN).
    """
    return f"{SHORT[env]} ε {epsilon:g}" + (f", λ {lam:g}" if lam is not None else "")


def paper_table(results: Sequence[Row]) -> list[str]:
    """
    README.md's table: each cell of the paper's Table 1 beside this package's mean over seeds.

    :param results: the lines of results/table1.csv.
    """
    lines = ["| env | ε | model | paper | sb3_bonn | seeds | met |", "|---|---|---|---|---|---|---|"]
    for env, eps, a, lam in sorted(PAPER_TABLE1, key=lambda k: (list(SHORT).index(k[0]), k[1], k[2] == "bonn", k[3] or 0)):
        reward, obs = PAPER_TABLE1[(env, eps, a, lam)]
        model = f"BONN λ {lam:g}" if a == "bonn" else "R-PG"
        rs = rows_of(results, env, eps, a, lam)
        ours = at(mean(rs, "reward_mean"), mean(rs, "obs_fraction")) if rs else "not run"
        met = verdict(env, eps, a, lam, rs) if rs else "-"
        lines.append(f"| {SHORT[env]} | {eps:g} | {model} | {at(reward, obs, paper=True)} | {ours} | {len(rs)} | {met} |")
    return lines


def bonn_table(results: Sequence[Row]) -> list[str]:
    """
    The results page's BONN rows: the paper, mean ± std over seeds, the verdict and its criterion,
    the command and the wall time of a run.

    :param results: the lines of results/table1.csv.
    """
    lines = ["| row | paper | reward | obs | seeds | met | criterion | wall s / run | command |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for env, eps, lam in paper_rows("bonn"):
        rs = rows_of(results, env, eps, "bonn", lam)
        text, _ = criterion(env, eps, "bonn", lam)
        paper = at(*PAPER_TABLE1[(env, eps, "bonn", lam)], paper=True)
        if not rs:
            lines.append(f"| {name(env, eps, lam)} | {paper} | not run | | 0 | - | {text} | | {command(env, eps, 'bonn')} |")
            continue
        lines.append(
            f"| {name(env, eps, lam)} | {paper} | {spread([float(r['reward_mean']) for r in rs])} | "
            f"{spread([float(r['obs_fraction']) for r in rs], percent=True)} | {len(rs)} | "
            f"{verdict(env, eps, 'bonn', lam, rs)} | {text} | {mean(rs, 'wall_s'):,.0f} | {command(env, eps, 'bonn')} |"
        )
    return lines


def rpg_table(results: Sequence[Row]) -> list[str]:
    """
    The results page's R-PG rows, with sb3-contrib's RecurrentPPO on the same full observation.

    :param results: the lines of results/table1.csv.
    """
    lines = ["| row | paper | R-PG reward | seeds | met | criterion | wall s / run | RecurrentPPO reward (seeds) | command |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for env, eps, _ in paper_rows("rpg"):
        rs = rows_of(results, env, eps, "rpg", None)
        peer = rows_of(results, env, eps, "recurrent_ppo", None)
        text, _ = criterion(env, eps, "rpg", None)
        peer_text = f"{spread([float(r['reward_mean']) for r in peer])} ({len(peer)})" if peer else "not run"
        ours = spread([float(r["reward_mean"]) for r in rs]) if rs else "not run"
        met = verdict(env, eps, "rpg", None, rs) if rs else "-"
        wall = f"{mean(rs, 'wall_s'):,.0f}" if rs else ""
        lines.append(
            f"| {name(env, eps)} | {PAPER_TABLE1[(env, eps, 'rpg', None)][0]:g} | {ours} | {len(rs)} | {met} | {text} | "
            f"{wall} | {peer_text} | {command(env, eps, 'rpg recurrent_ppo')} |"
        )
    return lines


def controls_table(results: Sequence[Row]) -> list[str]:
    """
    BONN against its two controls, the same network with the learned gate replaced by a coin and
    by a fixed period acquiring at the rate BONN reached on the same seed.

    :param results: the lines of results/table1.csv.
    """
    lines = ["| row | BONN | fixed period | coin | seeds | BONN ahead of both |", "|---|---|---|---|---|---|"]
    for env, eps, lam in paper_rows("bonn"):
        learned = {r["seed"]: r for r in rows_of(results, env, eps, "bonn", lam)}
        if not learned:
            continue
        cells, ahead = [], []
        for gate in ("periodic", "coin"):
            rs = rows_of(results, env, eps, f"bonn-{gate}", lam)
            if not rs:
                cells.append("not run")
                continue
            # Judged on the control's own seeds, as results/table1.md judges it.
            bonn = statistics.fmean(float(learned[r["seed"]]["reward_mean"]) for r in rs if r["seed"] in learned)
            ahead.append(table1_verdict(env, eps, f"bonn-{gate}", lam, mean(rs, "reward_mean"), 0.0, bonn))
            fewer = f" ({len(rs)})" if len(rs) < len(learned) else ""
            cells.append(at(mean(rs, "reward_mean"), mean(rs, "obs_fraction")) + fewer)
        both = "yes" if ahead == ["yes", "yes"] else ("no" if "no" in ahead else "-")
        runs = list(learned.values())
        bonn_point = at(mean(runs, "reward_mean"), mean(runs, "obs_fraction"))
        lines.append(f"| {name(env, eps, lam)} | {bonn_point} | {cells[0]} | {cells[1]} | {len(learned)} | {both} |")
    assert set(CONTROLS) == {"coin", "periodic"}  # the two columns above
    return lines


def missing_table(results: Sequence[Row]) -> list[str]:
    """
    The runs of the 5-seed Table 1 that results/table1.csv does not hold yet, with the command
    that trains them (a sweep skips the runs already written).

    :param results: the lines of results/table1.csv.
    """
    lines = ["| row | runs missing | command |", "|---|---|---|"]
    for env, eps in dict.fromkeys((env, eps) for env, eps, _, _ in PAPER_TABLE1):
        missing: dict[str, int] = {}
        for a, lam in [("rpg", None), ("recurrent_ppo", None)] + [(a, lam) for e, p, a, lam in PAPER_TABLE1
                                                                   if (e, p) == (env, eps) and a == "bonn"]:  # fmt: skip
            have = len(rows_of(results, env, eps, a, lam))
            label = "RecurrentPPO" if a == "recurrent_ppo" else ("R-PG" if a == "rpg" else f"BONN λ {lam:g}")
            if have < 5:
                missing[label] = 5 - have
            if a == "bonn":
                controls = sum(len(rows_of(results, env, eps, f"bonn-{g}", lam)) for g in CONTROLS)
                if controls < 10:
                    missing[f"controls λ {lam:g}"] = 10 - controls
        if missing:
            algos = sorted({"bonn" if "λ" in k else ("recurrent_ppo" if k == "RecurrentPPO" else "rpg") for k in missing})
            text = ", ".join(f"{v} {k}" for k, v in missing.items())
            lines.append(f"| {name(env, eps)} | {text} | {command(env, eps, ' '.join(algos))} |")
    return lines


def pareto_table(runs: Sequence[Row], env: str = "Rooms2x2-v0", epsilon: float = 0.25) -> list[str]:
    """
    The reward-against-cost points of Section 5.3, mean ± std over seeds, and the two targets:
    x = position dominates blind, and reaches the paper's point.

    :param runs: the lines of the Pareto sweep's runs file.
    :param env: the environment id.
    :param epsilon: the action noise.
    """
    bonn = [r for r in runs if r["algo"] == "bonn"]
    cells = group(bonn, "low_level", "lambda")
    lines = ["| λ | blind: reward | blind: obs | x = position: reward | x = position: obs | seeds |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    points: dict[str, list[tuple[float, float]]] = {"": [], "position": []}
    for lam in sorted({float(r["lambda"]) for r in bonn}):
        row = [f"{lam:g}"]
        for split in ("", "position"):
            rs = cells.get((split, str(lam)), [])
            row += [spread([float(r["reward_mean"]) for r in rs]), spread([float(r["obs_fraction"]) for r in rs], True)]
            points[split].append((mean(rs, "obs_fraction"), mean(rs, "reward_mean")))
        lines.append("| " + " | ".join(row) + f" | {len(cells.get(('', str(lam)), []))} |")
    rpg_runs = [r for r in runs if r["algo"] == "rpg"]
    rpg = [float(r["reward_mean"]) for r in rpg_runs]
    lines.append(f"| R-PG (obs 100%) | {spread(rpg)} | | | | {len(rpg)} |")
    limit = current_room_limit(env, epsilon)
    lines += [f"| current-room limit | {limit:.2f} | | | | |", ""]
    left = undominated(points[""], points["position"])
    paper = PAPER_PARETO[(env, epsilon)]
    reached = [p for p in points["position"] if p[0] <= paper[1] and p[1] >= paper[0]]
    lines.append(
        f"x = position dominates blind on the means: **{'yes' if not left else 'no'}** "
        f"({'every blind mean is dominated' if not left else f'{len(left)} blind means not dominated'}). "
        f"The paper's point, about {paper[0]:g} at ≤ {paper[1]:.0%}: **{'met' if reached else 'not met'}**"
        + (f" ({', '.join(at(r, o) for o, r in reached)})." if reached else ".")
        + f" Wall per run: {mean(bonn, 'wall_s'):,.0f} s (BONN), {mean(rpg_runs, 'wall_s'):,.0f} s (R-PG)."
    )
    return lines


# The options' targets: at most 1.3 acquisitions per room entered (x = position); in the maze a
# success of at least 95%, requests on at most 30% of steps, at least 70% of them at junctions.
MAX_PER_ROOM = 1.3
MAZE_TARGETS = (0.95, 0.30, 0.70)

# The figures of the options and the runs that made them (benchmarks/TUNING.md, "The options",
# records each run's wall time as measured). ``numbers`` reads the figure's JSON. They were trained
# on the torch reference path, which the --set of each asks for.
FIGURES: list[dict[str, Any]] = [
    dict(png="trajectories_Rooms3x3_position.png", what="Rooms3x3, x = position, λ 1, 25 M steps, seed 0",
         train="sb3-bonn train --algo bonn --env Rooms3x3-v0 --low-level position --seed 0 --timesteps 2.5e7 "
               "--set cost_warmup=0.8 batched=False \"policy_kwargs=dict(fast=False)\" --save MODEL.zip", wall=2866,
         analyze="sb3-bonn analyze trajectories MODEL.zip --env Rooms3x3-v0"),
    dict(png="tsne_Rooms3x3_position.png", what="the same Rooms3x3 model's option vectors",
         train="(the model above)", wall=None, analyze="sb3-bonn analyze tsne MODEL.zip --env Rooms3x3-v0"),
    dict(png="trajectories_Rooms2x2_position.png", what="Rooms2x2, x = position, λ 1, 4 M steps, seed 0",
         train="sb3-bonn train --algo bonn --env Rooms2x2-v0 --low-level position --seed 0 --timesteps 4e6 "
               "--set batched=False \"policy_kwargs=dict(fast=False)\" --save MODEL.zip", wall=438,
         analyze="sb3-bonn analyze trajectories MODEL.zip --env Rooms2x2-v0"),
    dict(png="tsne_Rooms2x2_position.png", what="the same Rooms2x2 model's option vectors",
         train="(the model above)", wall=None, analyze="sb3-bonn analyze tsne MODEL.zip --env Rooms2x2-v0"),
    dict(png="trajectories_Rooms2x2_dbonn.png", what="D-BONN (K = 9), Rooms2x2 blind, λ 1 after 2 M steps at 0, seed 0",
         train="sb3-bonn train --algo bonn --env Rooms2x2-v0 --seed 0 --timesteps 4e6 --save MODEL.zip "
               "--set cost_delay=0.5 cost_warmup=0.3 batched=False \"policy_kwargs=dict(n_options=9, fast=False)\"",
         wall=388, judged=False,
         analyze="sb3-bonn analyze trajectories MODEL.zip --env Rooms2x2-v0"),
    dict(png="maze_gamma07.png", what="OracleMaze, x = surroundings, λ 1, gamma 0.7, 8 M steps, seed 0 (the file's settings)",
         train="sb3-bonn train --algo bonn --env OracleMaze-v0 --seed 0 --set batched=False "
               "\"policy_kwargs=dict(fast=False)\" --save MODEL.zip", wall=1257,
         analyze="sb3-bonn analyze maze MODEL.zip"),
    dict(png="maze_8M.png", what="OracleMaze with the paper's gamma 0.99 and no entropy bonus, 8 M steps, seed 0 (superseded)",
         train="sb3-bonn train --algo bonn --env OracleMaze-v0 --seed 0 --timesteps 8e6 --save MODEL.zip "
               "--set gamma=0.99 ent_coef=0 gate_ent_coef=0 batched=False \"policy_kwargs=dict(fast=False)\"",
         wall=1331, analyze="sb3-bonn analyze maze MODEL.zip"),
]  # fmt: skip


def figure_numbers(numbers: dict[str, Any], judged: bool = True) -> str:
    """
    What a figure's JSON says, in a line: the rooms' acquisitions per room entered, the t-SNE's
    nearest-neighbour vote, the maze's requests.

    :param numbers: the JSON written by ``sb3-bonn analyze``.
    :param judged: say whether the figure's targets are met (x = position and the maze).
    """
    head = f"{numbers['reward_mean']:.2f} reward, success {100 * numbers['success_rate']:.0f}%"
    head += f" over {numbers['episodes']:.0f} episodes"
    looks = numbers["acquisitions_per_step"]
    figure = numbers.get("figure", {})
    if "goal_direction_knn_accuracy" in figure:
        return (f"{figure['points']} option vectors; a 5-nearest-neighbour vote tells the goal's direction "
                f"{100 * figure['goal_direction_knn_accuracy']:.1f}% of the time (the commonest direction: "
                f"{100 * figure['goal_direction_majority_share']:.1f}%)")  # fmt: skip
    if "acquisitions_per_room_entered" in numbers:
        per_room = numbers["acquisitions_per_room_entered"]
        met = f" (≤ {MAX_PER_ROOM}: {'met' if per_room <= MAX_PER_ROOM else 'not met'})" if judged else ""
        return f"{head}, {100 * looks:.1f}% of steps observed; **{per_room:.2f} acquisitions per room entered**{met}"
    junctions = numbers["share_of_acquisitions_at_junctions"]
    reached = numbers["success_rate"] >= MAZE_TARGETS[0] and looks <= MAZE_TARGETS[1] and junctions >= MAZE_TARGETS[2]
    return (f"{head}; requests on {100 * looks:.1f}% of steps, **{100 * junctions:.1f}% of them at junctions** "
            f"(targets {'met' if reached else 'not met'})")  # fmt: skip


def figures(results: Path = RESULTS) -> list[str]:
    """
    The options' figures, each with what it shows (from its JSON), the commands and the wall.

    :param results: the results folder.
    """
    lines = []
    for f in FIGURES:
        numbers = json.loads((results / f["png"].replace(".png", ".json")).read_text())
        what = f["what"][0].upper() + f["what"][1:]
        made = f"Trained by `{f['train']}` ({f['wall']:,} s), drawn by `{f['analyze']}`." if f["wall"] else \
            f"Drawn by `{f['analyze']}`."  # fmt: skip
        lines += [
            f"![{f['what']}](results/{f['png']})",
            "",
            f"*{what}: {figure_numbers(numbers, f.get('judged', True))}.* {made}",
            "",
        ]
    return lines[:-1]


def speed_table(results: Path = RESULTS) -> list[str]:
    """
    Training throughput beside SB3's A2C, from results/speed.json (``make bench-speed``): one
    environment (the first version of the file) or several (``envs``), each with its rounds.

    :param results: the results folder.
    """
    speed = json.loads((results / "speed.json").read_text())
    envs = speed["envs"] if "envs" in speed else {speed["env"]: speed}
    lines = ["| env | algorithm | steps/s, each round | median steps/s | median ratio to A2C |", "|---|---|---|---|---|"]
    for env, entry in envs.items():
        for algo, summary in entry["summary"].items():
            rounds = " / ".join(f"{r[algo]:,.0f}" for r in entry["rounds"])
            lines.append(f"| {env} | {algo} | {rounds} | {summary['steps_per_s_median']:,.0f} | "
                         f"{summary['ratio_to_a2c_median']:.2f} |")  # fmt: skip
    return lines


def blocks(results: Path = RESULTS) -> dict[str, list[str]]:
    """
    Every generated table, by its marker's name.

    :param results: the results folder.
    """
    table1 = read_results(results / "table1.csv")
    return {
        "paper": paper_table(table1),
        "table1-bonn": bonn_table(table1),
        "table1-rpg": rpg_table(table1),
        "controls": controls_table(table1),
        "missing": missing_table(table1),
        "pareto": pareto_table(read_results(results / "pareto_Rooms2x2-v0_eps0.25_runs.csv")),
        "figures": figures(results),
        "speed": speed_table(results),
    }


def fill(text: str, tables: dict[str, list[str]]) -> str:
    """
    ``text`` with every marked block replaced by its table.

    :param text: a page with ``<!-- report:NAME -->`` ... ``<!-- /report:NAME -->`` blocks.
    :param tables: the tables by name (:func:`blocks`).
    :raises KeyError: for a marker that names no table.
    """

    def replace(match: re.Match[str]) -> str:
        key = match.group(1)
        if key not in tables:
            raise KeyError(f"<!-- report:{key} --> names no table: choose from {sorted(tables)}")
        return f"<!-- report:{key} -->\n" + "\n".join(tables[key]) + f"\n<!-- /report:{key} -->"

    return re.sub(r"<!-- report:([\w-]+) -->\n.*?<!-- /report:\1 -->", replace, text, flags=re.S)


def main(argv: Sequence[str] | None = None) -> int:
    """
    Rewrite the pages' tables, or with ``--check`` say which page differs from the files.

    :param argv: the arguments (``None``: the command line's).
    :return: the exit status: 1 when ``--check`` found a page out of date.
    """
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only check that the pages hold the tables the files give")
    args = parser.parse_args(argv)
    tables = blocks()
    stale = []
    for page in PAGES:
        text = page.read_text()
        new = fill(text, tables)
        if new != text:
            stale.append(page)
            if not args.check:
                write_text(page, new)
    if args.check and stale:
        print("out of date (run python benchmarks/report.py): " + ", ".join(str(p.relative_to(ROOT)) for p in stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
