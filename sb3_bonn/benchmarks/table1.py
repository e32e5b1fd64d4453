"""Table 1 of the paper: its values, the runs of its rows and their controls, the verdicts and the report."""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from sb3_bonn.benchmarks.runs import EVAL_EPISODES, RESULTS_DIR, RunSpec, group, mean_std, read_results, with_settings
from sb3_bonn.common.output import write_text

# (env, epsilon, algo, lambda) -> the paper's (reward, %obs), from its Table 1.
PAPER_TABLE1: dict[tuple[str, float, str, float | None], tuple[float, float]] = {
    ("CartPole-v0", 0.0, "rpg", None): (200.0, 1.0),
    ("CartPole-v0", 0.0, "bonn", 0.5): (199.7, 0.06),
    ("CartPole-v0", 0.0, "bonn", 1.0): (190.3, 0.05),
    ("CartPole-v0", 0.25, "rpg", None): (196.0, 1.0),
    ("CartPole-v0", 0.25, "bonn", 0.5): (181.6, 0.26),
    ("CartPole-v0", 0.25, "bonn", 1.0): (172.2, 0.20),
    ("Rooms3x3-v0", 0.0, "rpg", None): (-3.3, 1.0),
    ("Rooms3x3-v0", 0.0, "bonn", 1.0): (-7.4, 0.36),
    ("Rooms3x3-v0", 0.25, "rpg", None): (-14.9, 1.0),
    ("Rooms3x3-v0", 0.25, "bonn", 1.0): (-16.3, 0.61),
    ("LunarLander-v3", 0.0, "rpg", None): (227.3, 1.0),
    ("LunarLander-v3", 0.0, "bonn", 0.5): (221.2, 0.16),
    ("LunarLander-v3", 0.0, "bonn", 5.0): (210.5, 0.06),
    ("LunarLander-v3", 0.25, "rpg", None): (109.3, 1.0),
    ("LunarLander-v3", 0.25, "bonn", 0.5): (91.6, 0.07),
    ("LunarLander-v3", 0.25, "bonn", 5.0): (90.4, 0.04),
}
CONTROLS = ("coin", "periodic")


def table1_rows(selection: Sequence[str] | None = None) -> list[tuple[str, float]]:
    """
    The (env, epsilon) rows of Table 1, optionally filtered by ``ENV`` or ``ENV:EPSILON`` names.

    :param selection: names of rows (``None`` or empty: every row).
    :raises ValueError: for a name that matches no row.
    """
    rows = list(dict.fromkeys((env, eps) for env, eps, _, _ in PAPER_TABLE1))
    if not selection:
        return rows
    chosen = []
    for name in selection:
        env, _, eps = name.partition(":")
        try:
            epsilon = float(eps) if eps else None
        except ValueError:
            raise ValueError(f"{name!r}: the part after ':' must be an epsilon, a number") from None
        match = [r for r in rows if r[0] == env and (epsilon is None or r[1] == epsilon)]
        if not match:
            raise ValueError(f"{name!r} is not a row of Table 1: choose from {sorted({f'{e}:{p}' for e, p in rows})}")
        chosen += [r for r in match if r not in chosen]
    return chosen


TABLE1_ALGOS = ("rpg", "recurrent_ppo", "bonn")  # the learned runs of a row; BONN brings its controls


def table1_specs(
    rows: Sequence[tuple[str, float]], seeds: int, timesteps: int | None = None, algos: Sequence[str] = TABLE1_ALGOS
) -> list[RunSpec]:
    """
    The learned runs of Table 1 (R-PG, BONN, and RecurrentPPO beside them) for ``rows``.

    :param rows: ``(env, epsilon)`` rows (:func:`table1_rows`).
    :param seeds: seeds ``0 .. seeds - 1`` of every run.
    :param timesteps: override every run's budget (``None``: the files').
    :param algos: which of :data:`TABLE1_ALGOS` to run.
    :raises ValueError: for an algorithm that is not one of them.
    """
    unknown = sorted(set(algos) - set(TABLE1_ALGOS))
    if unknown:
        raise ValueError(f"{unknown} not among the algorithms of Table 1: choose from {list(TABLE1_ALGOS)}")
    specs = []
    for env, eps in rows:
        for seed in range(seeds):
            for (e, p, algo, cost), _ in PAPER_TABLE1.items():
                if (e, p) == (env, eps):
                    specs.append(RunSpec(env, algo, seed, acquisition_cost=cost, epsilon=eps, timesteps=timesteps))
            specs.append(RunSpec(env, "recurrent_ppo", seed, epsilon=eps, timesteps=timesteps))
    return [s for s in specs if s.algo in algos]


def control_specs(bonn_rows: Iterable[dict[str, str]]) -> list[RunSpec]:
    """
    The controls of each finished BONN run: the same architecture and budget with the learned
    gate replaced by a coin, and by a fixed period, acquiring at the rate BONN was measured at.

    :param bonn_rows: the results-file rows of finished BONN runs.
    """
    specs = []
    for r in bonn_rows:
        spec = RunSpec.from_key(r["key"])
        rate = max(float(r["obs_fraction"]), 1e-3)
        specs += [dataclasses.replace(spec, gate=gate, gate_rate=round(rate, 4)) for gate in CONTROLS]
    return specs


def current_room_limit(env: str, epsilon: float) -> float | None:
    """
    The best expected return of an agent that sees only its current room, on a rooms
    environment (:func:`sb3_bonn_envs.room_tour_return`): the ceiling of R-PG and BONN there.

    :param env: the environment id.
    :param epsilon: the action noise.
    :return: the limit, or ``None`` for an environment that is not made of rooms.
    """
    from sb3_bonn_envs import room_tour_return, rooms_per_side

    if not env.startswith("Rooms"):
        return None
    return room_tour_return(rooms_per_side(env), epsilon)


def table1_verdict(
    env: str, epsilon: float, algo: str, cost: float | None, reward: float, obs: float, bonn_reward: float | None = None
) -> str:
    """
    Whether a row's mean over seeds reaches its target (benchmarks/README.md): ``"yes"``, ``"no"``,
    or ``"-"`` for a row without one (the RecurrentPPO peer, or a row the paper does not have).

    - BONN: reward >= the paper's at obs_fraction <= the paper's.
    - R-PG: within 2% of the paper's reward or better; on the rooms, within 1.0 of the
      current-room-only limit at the row's epsilon (the paper's figures were means over few
      episodes).
    - A control (``bonn-coin``, ``bonn-periodic``): BONN's mean reward on the same row and seeds above it.

    :param env: the environment id.
    :param epsilon: the action noise.
    :param algo: the results file's algorithm name.
    :param cost: lambda (``None`` for the peers without one).
    :param reward: the row's mean reward over seeds.
    :param obs: the row's mean obs_fraction over seeds.
    :param bonn_reward: the learned BONN's mean reward on the same row and lambda, over the seeds the
        control has (controls).
    """
    if algo in (f"bonn-{c}" for c in CONTROLS):
        return "-" if bonn_reward is None else ("yes" if bonn_reward > reward else "no")
    paper = PAPER_TABLE1.get((env, epsilon, algo, cost))
    if paper is None:
        return "-"
    if algo == "bonn":
        return "yes" if reward >= paper[0] and obs <= paper[1] else "no"
    limit = current_room_limit(env, epsilon)
    if limit is not None:
        return "yes" if reward >= limit - 1.0 else "no"
    return "yes" if reward >= paper[0] - 0.02 * abs(paper[0]) else "no"


def table1_report(results: Sequence[dict[str, str]], wall_s: float | None = None, ran: int | None = None) -> str:
    """
    Table 1 as Markdown: mean ± std over seeds beside the paper's value and whether the row's
    target is met, the peers and the controls on the same rows, and for the rooms the exact
    limits of the environments.

    :param results: the rows of the results file.
    :param wall_s: the wall time of the sweep that wrote the report.
    :param ran: how many runs that sweep trained (the rest were in the file already).
    """
    from sb3_bonn_envs import full_knowledge_return, rooms_per_side

    lines = [
        "# Table 1, reproduced",
        "",
        f"{EVAL_EPISODES} stochastic evaluation episodes per run (the authors' protocol), the deterministic "
        "policy beside; mean ± std over seeds. Reward is the task reward, without the acquisition cost; "
        "obs is acquisitions / steps. Met: BONN >= the paper's reward at <= its obs; R-PG within 2% of "
        "the paper's (the rooms: within 1.0 of the current-room limit); a control: BONN above it on the same seeds. "
        "The coin's deterministic columns are left out: below a rate of 0.5 its most likely choice is never to look.",
        "",
        "| env | ε | algo | λ | seeds | reward | obs | det. reward | det. obs | paper | met | steps | wall s/run |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = {"rpg": 0, "recurrent_ppo": 1, "bonn": 2, "bonn-coin": 3, "bonn-periodic": 4}

    def position(item: tuple[tuple[str, ...], list[dict[str, str]]]) -> tuple[Any, ...]:
        env, eps, algo, cost = item[0]
        return env, float(eps), float(cost or 0), order.get(algo, len(order))

    grouped = sorted(group(results, "env", "epsilon", "algo", "lambda").items(), key=position)
    by_seed = {key: {r["seed"]: float(r["reward_mean"]) for r in rs} for key, rs in grouped}

    def bonn_on_seeds(env: str, eps: str, cost: str, rs: list[dict[str, str]]) -> float | None:
        # A control is judged against BONN on its own seeds: a row whose controls are still
        # running would otherwise be judged against seeds the controls have not reached.
        bonn = by_seed.get((env, eps, "bonn", cost), {})
        rewards = [bonn[r["seed"]] for r in rs if r["seed"] in bonn]
        return sum(rewards) / len(rewards) if rewards else None

    for (env, eps, algo, cost), rs in grouped:
        values = {k: [float(r[k]) for r in rs] for k in ("reward_mean", "obs_fraction", "det_reward_mean",
                                                           "det_obs_fraction", "timesteps", "wall_s")}  # fmt: skip
        paper = PAPER_TABLE1.get((env, float(eps), algo, float(cost) if cost else None))
        met = table1_verdict(
            env, float(eps), algo, float(cost) if cost else None, sum(values["reward_mean"]) / len(rs),
            sum(values["obs_fraction"]) / len(rs), bonn_on_seeds(env, eps, cost, rs),
        )  # fmt: skip
        det = ["-", "-"] if algo == "bonn-coin" else [mean_std(values[k]) for k in ("det_reward_mean", "det_obs_fraction")]
        lines.append(
            f"| {env} | {eps} | {algo} | {cost or '-'} | {len(rs)} | {mean_std(values['reward_mean'])} | "
            f"{mean_std(values['obs_fraction'])} | {det[0]} | {det[1]} | "
            f"{f'{paper[0]} at {paper[1]:.0%}' if paper else '-'} | "
            f"{met} | {sum(values['timesteps']) / len(rs):.0f} | {sum(values['wall_s']) / len(rs):.0f} |"
        )
    rooms = sorted({(r["env"], float(r["epsilon"])) for r in results if r["env"].startswith("Rooms")})
    if rooms:
        lines += ["", "Exact limits of the rooms (`sb3_bonn_envs.limits`):", ""]
        for env, eps in rooms:
            lines.append(
                f"- {env}, ε = {eps}: knowing the map and the goal: {full_knowledge_return(rooms_per_side(env), eps):.2f}; "
                f"seeing only the current room: {current_room_limit(env, eps):.2f}"
            )
    # Wall times compare only on one machine: each run names its own.
    machines = sorted(group(results, "machine").items(), key=lambda item: -len(item[1]))
    where = [f"{len(rs)} on {m} ({sum(float(r['wall_s']) for r in rs):.0f} s)" for (m,), rs in machines]
    run_seconds = sum(float(r["wall_s"]) for r in results)
    lines += ["", f"The {len(results)} runs took {run_seconds:.0f} s of training in all (one core each), "
                  + (f"on {machines[0][0][0]}." if len(machines) == 1 else f"{', '.join(where)}.")]  # fmt: skip
    if wall_s is not None:
        trained = f"trained {ran} of them" if ran is not None else "ran"
        lines.append(f"The sweep that wrote this report {trained} in {wall_s:.0f} s of wall time.")
    return "\n".join(lines) + "\n"


QUICK_TIMESTEPS = 50_000


def run_table1(
    seeds: int = 5,
    rows: Sequence[str] | None = None,
    workers: int | None = None,
    quick: bool = False,
    timesteps: int | None = None,
    out: str | Path = RESULTS_DIR,
    tensorboard_log: str | None = None,
    log: Callable[[str], None] = print,
    algos: Sequence[str] = TABLE1_ALGOS,
    address: str | None = None,
) -> Path:
    """
    ``sb3-bonn benchmark table1``: train and evaluate the rows of Table 1 with their peers, then
    the coin and fixed-period controls at the rate each BONN run was measured at, on one Ray
    (:class:`~sb3_bonn.benchmarks.sweep.Sweep`).

    :param seeds: seeds per run.
    :param rows: ``ENV`` or ``ENV:EPSILON`` names (default: every row).
    :param algos: which of :data:`TABLE1_ALGOS` to run (``"bonn"`` with its controls); the report
        holds every finished run of the results file all the same.
    :param workers: the CPUs of a local Ray (default: the number of cores).
    :param quick: one seed on a short budget, to check the machinery (written apart).
    :param timesteps: override every run's budget.
    :param out: the results folder.
    :param tensorboard_log: one TensorBoard folder for every run.
    :param log: where progress lines go.
    :param address: a running Ray cluster's ``HOST:PORT`` (default: ``RAY_ADDRESS``, else a local Ray).
    :return: the Markdown table written.
    """
    from sb3_bonn.benchmarks.sweep import Sweep, SweepInterrupted

    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    selected = table1_rows(rows)
    table1_specs(selected, 1, algos=algos)  # a bad algorithm name fails here, before any run
    if quick:
        seeds, timesteps = 1, timesteps or QUICK_TIMESTEPS
    out = Path(out)
    name = "table1_quick" if quick else "table1"
    start = time.perf_counter()
    results = out / f"{name}.csv"
    before = len(read_results(results))
    failures: list[str] = []
    learned_specs = table1_specs(selected, seeds, timesteps, algos)
    sweep = Sweep(results, workers, tensorboard_log, log=log, address=address)
    sweep.check(learned_specs)
    with sweep:

        def finished(specs: list[RunSpec]) -> list[dict[str, str]]:
            """The finished rows of ``specs``; a failed run is kept for the end, the rest go on."""
            try:
                sweep.run(specs)
            except SweepInterrupted:
                raise
            except RuntimeError as error:
                failures.append(str(error))
            keys = {with_settings(s).key for s in specs}
            return [r for r in read_results(results) if r["key"] in keys]

        learned = finished(learned_specs)
        finished(control_specs(r for r in learned if r["algo"] == "bonn"))
        report = out / f"{name}.md"
        ran = len(read_results(results)) - before
        # Every row of the results file on this sweep's budget, not only this sweep's rows: a sweep
        # of some rows keeps the others in the report.
        budget = [r for r in read_results(results) if json.loads(r["key"])["timesteps"] == timesteps]
        write_text(report, table1_report(budget, time.perf_counter() - start, ran))
    log(f"wrote {results} and {report}")
    if failures:
        raise RuntimeError("\n".join(failures))
    return report
