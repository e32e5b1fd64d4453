"""
The Pareto front of the paper's Figure "compa": BONN's reward against its cost over lambda, or
over target acquisition rates (``target_obs_rate``, not in the paper), each one point of a front.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from sb3_bonn.benchmarks.runs import EVAL_EPISODES, RESULTS_DIR, RunSpec, group, mean_std
from sb3_bonn.benchmarks.table1 import current_room_limit
from sb3_bonn.common.acquisition import check_cost
from sb3_bonn.common.lagrangian import check_rate
from sb3_bonn.common.output import pyplot, write_text

# (env, epsilon) -> the paper's point of Section 5.3, (reward, obs_fraction): the x = position
# agent's "about -18 at 16%" on the 2 x 2 rooms with action noise.
PAPER_PARETO: dict[tuple[str, float], tuple[float, float]] = {("Rooms2x2-v0", 0.25): (-18.0, 0.16)}
# What a front can be swept over: the results column of the swept setting -> its name in reports.
SWEPT = {"lambda": "λ", "target_obs_rate": "target"}
DEFAULT_LAMBDAS = (0.1, 0.3, 0.5, 1.0, 2.0, 4.0)
TARGET_TOLERANCE = 0.01  # a target rate is held if the evaluation's obs is within this of it


def dominates(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """
    Whether the point ``a`` = ``(obs_fraction, reward)`` dominates ``b``: as few or fewer looks
    and as much or more reward.

    :param a: the point that may dominate.
    :param b: the point judged.
    """
    return a[0] <= b[0] and a[1] >= b[1]


def undominated(points: Iterable[tuple[float, float]], by: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """
    The points ``(obs_fraction, reward)`` that no point of ``by`` dominates (:func:`dominates`).

    :param points: the points to judge.
    :param by: the points they are judged against.
    """
    return [p for p in points if not any(dominates(q, p) for q in by)]


def _setting(split: str) -> str:
    """A results row's ``low_level`` as the name of its setting: ``blind`` or ``x=<keys>``."""
    return "blind" if not split else "x=" + split.replace(" ", "+")


def _mean_points(rows: Iterable[dict[str, str]], by: str = "lambda") -> dict[str, dict[float, tuple[float, float]]]:
    """
    The BONN rows' mean ``(obs_fraction, reward)`` for each setting and value of the swept column
    ``by`` (a key of :data:`SWEPT`): the points of the fronts.
    """
    points: dict[str, dict[float, tuple[float, float]]] = {}
    for (algo, split, value), rs in group(rows, "algo", "low_level", by).items():
        if algo == "bonn":
            obs, reward = (sum(float(r[k]) for r in rs) / len(rs) for k in ("obs_fraction", "reward_mean"))
            points.setdefault(_setting(split), {})[float(value)] = (obs, reward)
    return points


def _held(rows: Sequence[dict[str, str]], target: float) -> str:
    """Whether the runs of one target rate held it: the mean obs against it, the seeds within, the final lambda."""
    obs = [float(r["obs_fraction"]) for r in rows]
    mean = sum(obs) / len(obs)

    def held(o: float) -> bool:
        return round(abs(o - target), 12) <= TARGET_TOLERANCE  # rounded: 0.06 against 0.05 is within

    within = sum(map(held, obs))
    verdict = "within" if held(mean) else f"off by {mean - target:+.3f}"
    final = [float(r["final_lambda"]) for r in rows if r["final_lambda"]]
    return f"obs {mean:.3f}, {verdict} ({within} of {len(obs)} seeds within); λ at the end {mean_std(final)}"


def pareto_report(rows: Sequence[dict[str, str]], env: str, epsilon: float, by: str = "lambda") -> str:
    """
    The Pareto sweep as Markdown: each (setting, swept value) point as mean ± std over seeds, and
    the targets of Section 5.3 judged from the runs: which blind points no point of the other
    setting dominates, on the means and seed by seed, and whether that setting reaches the
    paper's point. Swept over target rates, a second table says for each point whether its
    evaluation obs is within :data:`TARGET_TOLERANCE` of its target, and where lambda ended.

    :param rows: the sweep's rows of its results file.
    :param env: the environment id.
    :param epsilon: the action noise.
    :param by: the swept column, ``"lambda"`` or ``"target_obs_rate"`` (:data:`SWEPT`).
    """
    if by not in SWEPT:
        raise ValueError(f"a front is swept over one of {sorted(SWEPT)}, not {by!r}")
    name = SWEPT[by]
    bonn = [r for r in rows if r["algo"] == "bonn"]
    settings = list(dict.fromkeys(_setting(r["low_level"]) for r in sorted(bonn, key=lambda r: r["low_level"])))
    values = sorted({float(r[by]) for r in bonn})
    runs = {(_setting(split), float(value)): rs for (split, value), rs in group(bonn, "low_level", by).items()}

    def cell(rs: Sequence[dict[str, str]], value: float) -> str:
        rewards, obs = ([float(r[k]) for r in rs] for k in ("reward_mean", "obs_fraction"))
        return f"{mean_std(rewards)} at {mean_std(obs)} ({len(rs)} seeds)"

    def table(text: Callable[[Sequence[dict[str, str]], float], str]) -> list[str]:
        """A row a swept value, a column a setting, each cell ``text`` of its runs (``-``: none)."""
        return [f"| {name} | " + " | ".join(settings) + " |", "|---" * (len(settings) + 1) + "|"] + [
            f"| {value:g} | " + " | ".join(text(rs, value) if (rs := runs.get((s, value))) else "-" for s in settings) + " |"
            for value in values
        ]

    def shown(value: float, o: float, r: float) -> str:
        return f"{name} {value:g}: {r:.2f} at {o:.3f}"

    lines = [
        f"# Reward against cost: {env}, ε = {epsilon}",
        "",
        f"{EVAL_EPISODES} stochastic evaluation episodes per run; reward mean ± std over seeds at obs "
        "(acquisitions / steps) mean ± std. A point dominates another with as few or fewer looks and as "
        "much or more reward.",
        "",
        *table(cell),
    ]
    rpg = [float(r["reward_mean"]) for r in rows if r["algo"] == "rpg"]
    if rpg:
        lines.append(f"| R-PG (obs 1) | {mean_std(rpg)} ({len(rpg)} seeds) |" + " |" * (len(settings) - 1))
    limit = current_room_limit(env, epsilon)
    if limit is not None:
        lines.append(f"| current-room limit (obs 1) | {limit:.2f} |" + " |" * (len(settings) - 1))
    lines.append("")
    if by == "target_obs_rate":
        lines += [f"Each target held, the evaluation's obs within ±{TARGET_TOLERANCE:g} of it (λ at the end: the "
                  "multiplier where training left it):", "", *table(_held), ""]  # fmt: skip
    paper = PAPER_PARETO.get((env, epsilon))
    means = _mean_points(bonn, by)
    by_seed = sorted(group(bonn, "seed").items(), key=lambda item: int(item[0][0]))

    def blind_left(points: dict[str, dict[float, tuple[float, float]]], other: str) -> str:
        left = [(c, *p) for c, p in points["blind"].items() if undominated([p], list(points[other].values()))]
        return ", ".join(shown(*x) for x in left) if left else "none"

    for other in (s for s in settings if s != "blind"):
        lines.append(
            f"- {other} against blind, on the means: blind points no {other} point dominates: {blind_left(means, other)}."
        )
        per_seed = [f"seed {seed}: {blind_left(pts, other)}" for (seed,), rs in by_seed
                    if "blind" in (pts := _mean_points(rs, by)) and other in pts]  # fmt: skip
        lines.append(
            f"- The same seed by seed (each seed's blind runs against its {other} runs): " + "; ".join(per_seed) + "."
        )
        if paper is not None:
            reached = [(v, o, r) for v, (o, r) in means[other].items() if o <= paper[1] and r >= paper[0]]
            lines.append(
                f"- The paper's point, about {paper[0]:g} at <= {paper[1]:.0%} obs, by the {other} means: "
                + (", ".join(shown(*x) for x in reached) + ": met" if reached else "not met")
                + "."
            )
    return "\n".join(lines) + "\n"


def pareto_front(points: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    """
    The points ``(obs_fraction, reward)`` that no other point dominates (:func:`dominates`), by obs.

    :param points: ``(obs_fraction, reward)`` pairs.
    """
    distinct = set(points)
    return sorted(p for p in distinct if not any(dominates(q, p) for q in distinct if q != p))


def run_pareto(
    env: str = "Rooms2x2-v0",
    epsilon: float = 0.25,
    lambdas: Sequence[float] | None = None,
    seeds: int = 3,
    workers: int | None = None,
    timesteps: int | None = None,
    low_level: Sequence[str] | Sequence[int] = ("position",),
    out: str | Path = RESULTS_DIR,
    tensorboard_log: str | None = None,
    log: Callable[[str], None] = print,
    address: str | None = None,
    targets: Sequence[float] | None = None,
) -> Path:
    """
    ``sb3-bonn benchmark pareto``: the paper's Figure "compa". BONN over a sweep of lambda in
    the blind setting and with ``low_level``, R-PG beside; each (setting, lambda) is one point,
    the mean over seeds; the front of each setting is written as CSV and drawn as a PNG, with
    each run's own point faint beside it, labelled by its lambda.

    With ``targets`` the sweep is over target acquisition rates instead (BONN's
    ``target_obs_rate``, lambda the Lagrange multiplier from the file's ``acquisition_cost``; not
    in the paper): the same front, report and figure, each point a target, written to
    ``pareto_<env>_eps<epsilon>_targets*``; the report says whether each point held its target
    and where lambda ended (:func:`pareto_report`).

    :param env: the environment id.
    :param epsilon: the action noise.
    :param lambdas: the acquisition costs of the sweep (default, without ``targets``:
        :data:`DEFAULT_LAMBDAS`).
    :param seeds: seeds per point.
    :param workers: the CPUs of a local Ray (default: the number of cores).
    :param timesteps: override every run's budget.
    :param low_level: what goes to ``x`` in the second setting (the first is blind).
    :param out: the results folder.
    :param tensorboard_log: one TensorBoard folder for every run.
    :param log: where progress lines go.
    :param address: a running Ray cluster's ``HOST:PORT`` (default: ``RAY_ADDRESS``, else a local Ray).
    :param targets: target acquisition rates in (0, 1], swept instead of ``lambdas``.
    :return: the PNG written.
    """
    if lambdas is not None and targets is not None:
        raise ValueError("give lambdas or targets, not both: a front is swept over one of them")
    if targets is not None:
        if not targets:
            raise ValueError("targets must be a non-empty list of rates in (0, 1], got none")
        by, values = "target_obs_rate", [check_rate(target) for target in targets]
    else:
        if lambdas is not None and not lambdas:
            raise ValueError("lambdas must be a non-empty list of costs >= 0, got none")
        by, values = "lambda", [check_cost(cost) for cost in (DEFAULT_LAMBDAS if lambdas is None else lambdas)]
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    settings = {"blind": None, "x=" + "+".join(map(str, low_level)): tuple(low_level)}
    specs = [RunSpec(env, "rpg", s, epsilon=epsilon, timesteps=timesteps) for s in range(seeds)]
    swept = [{"target_obs_rate": v} if by == "target_obs_rate" else {"acquisition_cost": v} for v in values]
    specs += [RunSpec(env, "bonn", s, epsilon=epsilon, low_level=split, timesteps=timesteps, **price)
              for split in settings.values() for price in swept for s in range(seeds)]  # fmt: skip
    plt = pyplot()  # before the sweep: a missing matplotlib fails now, not after hours of runs
    out = Path(out)
    stem = f"pareto_{env}_eps{epsilon}" + ("_targets" if by == "target_obs_rate" else "")
    from sb3_bonn.benchmarks.sweep import run_sweep

    rows = run_sweep(specs, out / f"{stem}_runs.csv", workers=workers, tensorboard_log=tensorboard_log, log=log,
                     address=address)  # fmt: skip
    points = _mean_points(rows, by)
    runs: dict[str, list[tuple[float, float]]] = {}  # each run's own point: a mean can sit where no policy did
    for (split,), rs in group((r for r in rows if r["algo"] == "bonn"), "low_level").items():
        runs[_setting(split)] = [(float(r["obs_fraction"]), float(r["reward_mean"])) for r in rs]
    rpg = [float(r["reward_mean"]) for r in rows if r["algo"] == "rpg"]
    front_csv = io.StringIO()
    writer = csv.writer(front_csv)
    writer.writerow(["setting", by, "obs_fraction", "reward_mean", "on_front"])
    for setting, pts in points.items():
        front = set(pareto_front(pts.values()))
        for value, (o, r) in sorted(pts.items()):
            writer.writerow([setting, value, o, r, (o, r) in front])
    if rpg:
        writer.writerow(["rpg", "", 1.0, sum(rpg) / len(rpg), ""])
    limit = current_room_limit(env, epsilon)
    if limit is not None:  # what an agent with y at every step can reach: the ceiling of both fronts
        writer.writerow(["current-room limit", "", 1.0, limit, ""])
    write_text(out / f"{stem}_front.csv", front_csv.getvalue())

    fig, ax = plt.subplots(figsize=(5, 3.5))
    for setting, pts in points.items():
        front = pareto_front(pts.values())
        (line,) = ax.plot([o for o, _ in front], [r for _, r in front], marker="o", label=f"BONN, {setting} (means)")
        colour = line.get_color()
        # The means off the front, hollow; each run's own point, faint.
        ax.plot(
            [o for o, _ in pts.values()], [r for _, r in pts.values()], linestyle="none", marker="o", mfc="none", color=colour
        )
        ax.scatter([o for o, _ in runs[setting]], [r for _, r in runs[setting]], s=12, alpha=0.4, color=colour)
        for value, (o, r) in pts.items():
            ax.annotate(f"{value:g}", (o, r), textcoords="offset points", xytext=(3, 3), fontsize=6, color=colour)
    if rpg:
        ax.axhline(sum(rpg) / len(rpg), color="grey", linestyle="--", label="R-PG (obs = 1)")
    if limit is not None:
        ax.axhline(limit, color="black", linestyle=":", label="current-room limit")
    ax.set_xlabel("obs fraction (acquisitions / steps)")
    ax.set_ylabel("reward")
    ax.set_title(f"{env}, ε = {epsilon}: reward against cost,\npoints by {SWEPT[by]}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = out / f"{stem}.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    write_text(out / f"{stem}.md", pareto_report(rows, env, epsilon, by))
    log(f"wrote {out / f'{stem}_runs.csv'}, {out / f'{stem}_front.csv'}, {out / f'{stem}.md'} and {png}")
    return png
