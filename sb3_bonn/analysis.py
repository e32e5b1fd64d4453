"""What the options learned look like (Section 5.4 of the paper): trajectories with their
acquisition points, t-SNE of the option vectors, and the numbers the paper only shows as pictures.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from sb3_bonn.bonn import BONN
from sb3_bonn.common.output import pyplot, write_text
from sb3_bonn.common.rollout import obs_fraction
from sb3_bonn.common.vec_env import EnvSource
from sb3_bonn.zoo import load_model, make_env_source
from sb3_bonn_envs.maze import CELL_KINDS, OracleMazeEnv, cell_kind
from sb3_bonn_envs.rooms import ROOM, map_cell, rooms_per_side


@dataclass
class Step:
    """
    One step of a recorded episode, with what the figures and statistics need: ``cell`` is where
    the step took the agent (the path); ``room`` and ``junction`` describe where it stood when it
    chose, which is where an acquisition is made.
    """

    cell: tuple[int, int]
    room: tuple[int, int] | None
    goal: tuple[int, int]
    acquired: bool
    option_index: int  # D-BONN's current option (-1: none yet, or continuous options)
    option: np.ndarray | None  # the option vector computed at this step, where acquired
    junction: bool = False
    alone_right: float | None = None  # maze: P(the planner's action) had the actor not asked at this step


@dataclass
class Episode:
    """A recorded episode: its start cell, its steps, and how it ended."""

    start: tuple[int, int]
    steps: list[Step] = field(default_factory=list)
    reward: float = 0.0
    success: bool = False
    planner_calls: int = 0
    walls: np.ndarray | None = None  # the maze of the episode (each has its own)


def record_episodes(model: BONN, env: EnvSource, n_episodes: int, seed: int = 0, deterministic: bool = False) -> list[Episode]:
    """
    Run ``n_episodes`` episodes of a BONN model one at a time and record every step: the cell,
    room and goal the environment reports in ``info``, whether ``y`` was acquired, the option
    index (D-BONN) and the option vector computed at each acquisition.

    :param model: a trained BONN (or D-BONN).
    :param env: the environment, wrapped as the model was trained.
    :param n_episodes: episodes to record.
    :param seed: seed of the environment and of torch's generator.
    :param deterministic: use the most likely choices.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    th.manual_seed(seed)
    # One environment object: the maze's map and the rooms' cells are read from it.
    vec_env = model.prepare_env(env, n_envs=1, seed=seed, batched=False)
    episodes: list[Episode] = []
    obs = vec_env.reset()
    info = vec_env.reset_infos[0]
    if "cell" not in info:
        raise ValueError("the environment reports no info['cell']: trajectories need the rooms or the maze")
    state, start = None, np.ones(1, dtype=bool)
    has_maze = vec_env.has_attr("walls")

    def new_episode(start: tuple[int, int]) -> Episode:
        return Episode(start=start, walls=np.array(vec_env.get_attr("walls")[0]) if has_maze else None)

    episode = new_episode(tuple(info["cell"]))
    while len(episodes) < n_episodes:
        alone_right = None
        if has_maze:  # y is the planner's instruction: how likely the actor is to do as told without it
            before = model.policy.initial_state(1) if state is None or start[0] else tuple(map(th.as_tensor, state))
            probs = model.policy.action_probs_without_y({k: th.as_tensor(v) for k, v in obs.items()}, before)
            alone_right = float(probs[0, int(np.argmax(obs["y"][0]))])
        action, state = model.predict(obs, state=state, episode_start=start, deterministic=deterministic)
        obs, rewards, dones, infos = vec_env.step(action)
        where, info = info, infos[0]  # where the agent chose, and the step's own info
        acquired = bool(action[0][0])
        assert state is not None
        episode.steps.append(
            Step(
                cell=tuple(info["cell"]),  # the step's own info, even when the episode ends
                room=tuple(where["room"]) if "room" in where else None,
                goal=tuple(info["goal"]),
                acquired=acquired,
                option_index=int(state[2][0, 0]) - 1,
                option=state[1][0].copy() if acquired else None,
                junction=bool(where.get("junction", False)),
                alone_right=alone_right,
            )
        )
        episode.reward += float(info.get("task_reward", rewards[0]))  # the task's, as evaluate() counts it
        start = dones
        if dones[0]:
            # The rooms and the maze terminate only at the goal.
            episode.success = not info.get("TimeLimit.truncated", False)
            episode.planner_calls = int(info.get("planner_calls", 0))
            episodes.append(episode)
            info = vec_env.reset_infos[0]
            episode = new_episode(tuple(info["cell"]))
    return episodes


def option_statistics(episodes: Sequence[Episode]) -> dict[str, float]:
    """
    The numbers behind the figures: mean option length (steps from one acquisition to the
    next, or to the episode's end), acquisitions per room entered (the start room counts as
    entered at the first step), and for the maze the share of acquisitions made at junctions
    (cells with 3 or more open neighbours), the success rate and the planner calls per episode
    (the environment plans at every step, since the wrapper hides ``y`` rather than skipping it:
    the acquisitions per episode are the calls an agent-driven planner would make).

    In the maze each step is also told by the cell the agent chose in: the first step of the
    episode (``start``), then junctions, corridors, bends and dead ends
    (:func:`sb3_bonn_envs.maze.cell_kind`); ``request_rate_<kind>`` is the share of those steps
    with a request, ``share_of_requests_<kind>`` the share of all requests made there, and
    ``alone_right_<kind>`` the mean probability that the actor would have taken the planner's
    action there without asking (:meth:`~sb3_bonn.BonnPolicy.action_probs_without_y`): whether
    a request was needed.

    :param episodes: recorded episodes (:func:`record_episodes`).
    """
    lengths, acquisitions, entries = [], 0, 0
    at_junction, junction_steps, n_steps = 0, 0, 0
    kinds = ("start", *CELL_KINDS)
    kind_steps, kind_requests = dict.fromkeys(kinds, 0), dict.fromkeys(kinds, 0)
    kind_alone: dict[str, list[float]] = {kind: [] for kind in kinds}
    per_episode: list[int] = []  # acquisitions of each episode, for the paper's %obs
    for episode in episodes:
        before = acquisitions
        since, previous_room, here = None, None, episode.start
        for t, step in enumerate(episode.steps):
            n_steps += 1
            if step.room is not None and step.room != previous_room:
                entries += 1
            previous_room = step.room
            if episode.walls is not None:
                kind = "start" if t == 0 else cell_kind(episode.walls, here)
                kind_steps[kind] += 1
                kind_requests[kind] += step.acquired
                if step.alone_right is not None:
                    kind_alone[kind].append(step.alone_right)
            here = step.cell
            if step.acquired:
                acquisitions += 1
                at_junction += step.junction
                if since is not None:
                    lengths.append(since)
                since = 0
            if since is not None:
                since += 1
            junction_steps += step.junction
        if since is not None:
            lengths.append(since)
        per_episode.append(acquisitions - before)
    stats: dict[str, float] = {
        "episodes": float(len(episodes)),
        "steps": float(n_steps),
        "acquisitions": float(acquisitions),
        # Pooled over every step (the maze targets count requests per step) and, beside it, the
        # paper's %obs, averaged over episodes as evaluate() reports it.
        "acquisitions_per_step": acquisitions / max(n_steps, 1),
        "obs_fraction": obs_fraction(per_episode, [max(len(e.steps), 1) for e in episodes]),
        "acquisitions_per_episode": acquisitions / max(len(episodes), 1),
        "mean_option_length": float(np.mean(lengths)) if lengths else float("nan"),
        "reward_mean": float(np.mean([e.reward for e in episodes])),
        "success_rate": float(np.mean([e.success for e in episodes])),
    }
    if entries:
        stats["acquisitions_per_room_entered"] = acquisitions / entries
    if any(e.planner_calls for e in episodes):  # the maze
        stats["share_of_acquisitions_at_junctions"] = at_junction / acquisitions if acquisitions else float("nan")
        stats["share_of_steps_at_junctions"] = junction_steps / n_steps
        stats["planner_calls_per_episode"] = float(np.mean([e.planner_calls for e in episodes]))
        for kind in kinds if any(e.walls is not None for e in episodes) else ():
            name = kind.replace(" ", "_")
            stats[f"request_rate_{name}"] = kind_requests[kind] / kind_steps[kind] if kind_steps[kind] else float("nan")
            stats[f"share_of_requests_{name}"] = kind_requests[kind] / acquisitions if acquisitions else float("nan")
            if kind_alone[kind]:
                stats[f"alone_right_{name}"] = float(np.mean(kind_alone[kind]))
    return stats


def goal_direction(step: Step) -> str:
    """
    Where the goal lies from the agent's room: ``here``, or a compass direction (``N``, ``SE``, ...).

    :param step: a recorded step in the rooms.
    """
    assert step.room is not None
    gi, gj = step.goal[0] // ROOM, step.goal[1] // ROOM
    di, dj = np.sign(gi - step.room[0]), np.sign(gj - step.room[1])
    return {(-1, 0): "N", (1, 0): "S", (0, -1): "W", (0, 1): "E", (-1, -1): "NW", (-1, 1): "NE",
            (1, -1): "SW", (1, 1): "SE"}.get((int(di), int(dj)), "here")  # fmt: skip


def plot_trajectories(
    episodes: Sequence[Episode],
    walls: np.ndarray,
    path: Path,
    title: str,
    to_map: Callable[[tuple[int, int]], tuple[int, int]] = lambda cell: cell,
) -> dict[str, Any]:
    """
    Draw episodes over a wall map (``True`` = wall), each acquisition marked by a dot where it
    was made; D-BONN segments are coloured by option index. Returns the data drawn.

    :param episodes: recorded episodes.
    :param walls: the map.
    :param path: the PNG to write.
    :param title: the figure's title.
    :param to_map: where an environment cell is on the map.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(walls, cmap="Greys", vmin=0, vmax=1.5)
    marked = 0
    cmap = plt.get_cmap("tab10")
    for n, episode in enumerate(episodes):
        cells = [episode.start] + [s.cell for s in episode.steps]
        points = np.array([to_map(c) for c in cells], dtype=float)
        jitter = (n - len(episodes) / 2) * 0.06
        discrete = any(s.option_index >= 0 for s in episode.steps)
        for t, step in enumerate(episode.steps):
            colour = cmap(step.option_index % 10) if discrete else cmap(n % 10)
            ax.plot(points[t : t + 2, 1] + jitter, points[t : t + 2, 0] + jitter, color=colour, lw=1.5)
            if step.acquired:
                # The acquisition at step t is made where the agent stood before moving.
                ax.scatter(points[t, 1] + jitter, points[t, 0] + jitter, color=colour, s=25, zorder=3, edgecolor="k")
                marked += 1
        goal = to_map(episode.steps[0].goal)
        ax.scatter(goal[1], goal[0], marker="*", s=120, color=cmap(n % 10), edgecolor="k", zorder=4)
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return {"episodes": len(episodes), "marked_points": marked}


def rooms_walls(k: int) -> np.ndarray:
    """
    The rooms' wall map (``True`` = wall), drawn from the environment's text map.

    :param k: rooms per side.
    """
    from sb3_bonn_envs.rooms import RoomsEnv, render_text

    env = RoomsEnv(k=k)
    env.reset(seed=0)
    text = render_text(env).replace("A", ".").replace("G", ".")
    return np.array([[ch == "#" for ch in row] for row in text.splitlines()])


def plot_tsne(episodes: Sequence[Episode], path: Path, seed: int = 0) -> dict[str, Any]:
    """
    The option vectors computed at acquisitions, embedded in 2-D by scikit-learn's t-SNE,
    coloured by where the goal lies from the agent's room (Figure tsne).

    :param episodes: recorded rooms episodes (:func:`record_episodes` with the option vectors).
    :param path: the PNG to write.
    :param seed: t-SNE's seed.
    :return: the numbers drawn: points, labels and how well the vectors tell the goal's direction.
    """
    from sklearn.manifold import TSNE

    vectors, labels = [], []
    for episode in episodes:
        for step in episode.steps:
            if step.acquired and step.option is not None:
                vectors.append(step.option)
                labels.append(goal_direction(step))
    if len(vectors) < 5:
        raise ValueError(f"only {len(vectors)} acquisitions were recorded: record more episodes for a t-SNE")
    embedded = TSNE(n_components=2, perplexity=min(30, len(vectors) - 1), random_state=seed).fit_transform(np.array(vectors))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 4))
    for label in sorted(set(labels)):
        chosen = [i for i, lab in enumerate(labels) if lab == label]
        ax.scatter(embedded[chosen, 0], embedded[chosen, 1], s=10, label=f"goal {label}")
    ax.legend(fontsize=7, markerscale=2)
    ax.set_title("option vectors at acquisitions (t-SNE)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    counts = {lab: labels.count(lab) for lab in sorted(set(labels))}
    return {
        "points": len(vectors),
        "labels": counts,
        # How well the option vector, not its 2-D picture, tells where the goal is, against the
        # share of the commonest direction (what a vector that says nothing would score).
        "goal_direction_knn_accuracy": knn_accuracy(np.array(vectors), labels),
        "goal_direction_majority_share": max(counts.values()) / len(labels),
    }


def knn_accuracy(vectors: np.ndarray, labels: Sequence[str], k: int = 5) -> float:
    """
    Leave-one-out accuracy of a ``k``-nearest-neighbour vote (Euclidean) that predicts each
    point's label from the others'; a tie goes to the label of the nearest of the tied.

    :param vectors: ``(n, d)`` points.
    :param labels: the ``n`` labels.
    :param k: neighbours that vote.
    """
    n = len(labels)
    if n < 2 or len(vectors) != n:
        raise ValueError(f"knn_accuracy needs as many labels as points, at least 2; got {len(vectors)} and {n}")
    distances = ((vectors[:, None, :] - vectors[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(distances, np.inf)
    neighbours = np.argsort(distances, axis=1, kind="stable")[:, : min(k, n - 1)]
    right = 0
    for i, row in enumerate(neighbours):
        votes = [labels[j] for j in row]
        top = max(votes.count(v) for v in votes)
        right += next(v for v in votes if votes.count(v) == top) == labels[i]
    return right / n


def analyze(
    kind: str, model_path: str | Path, env_id: str, episodes: int = 200, epsilon: float = 0.0,
    out: str | Path = "analysis", seed: int = 0, drawn: int = 4,
) -> dict[str, Any]:  # fmt: skip
    """
    ``sb3-bonn analyze {trajectories,tsne,maze}``: record episodes of a saved model, draw the
    figure and write the numbers to ``<out>/<kind>.json``.

    :param kind: ``"trajectories"``, ``"tsne"`` or ``"maze"``.
    :param model_path: a saved BONN model.
    :param env_id: the environment id.
    :param episodes: episodes recorded: the numbers (and the t-SNE) are over all of them.
    :param epsilon: the action noise.
    :param out: the folder written.
    :param seed: seed of the recorded episodes.
    :param drawn: episodes drawn on the trajectory figure (the maze draws one: each has its map).
    :return: the numbers written.
    """
    if kind not in ("trajectories", "tsne", "maze"):
        raise ValueError(f"unknown analysis {kind!r}: choose trajectories, tsne or maze")
    if drawn < 1:
        raise ValueError(f"drawn must be >= 1, got {drawn}")
    model = load_model(model_path)
    if not isinstance(model, BONN):
        raise ValueError(f"{model_path} is not a BONN model: only BONN has acquisitions and options to show")
    # Whatever can be wrong with the request fails before any episode is recorded: the kind of
    # environment (the rooms' figures read the rooms' map, the t-SNE colours by room) and the
    # plotting libraries.
    walls = None
    if kind == "maze":
        probe = gym.make(env_id)
        is_maze = isinstance(probe.unwrapped, OracleMazeEnv)
        probe.close()
        if not is_maze:
            raise ValueError(f"{env_id} is not the oracle maze")
    else:
        k = rooms_per_side(env_id)  # raises for an environment without rooms
        walls = rooms_walls(k) if kind == "trajectories" else None
    pyplot()
    if kind == "tsne":
        import sklearn.manifold  # noqa: F401
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    recorded = record_episodes(model, make_env_source(env_id, epsilon), episodes, seed=seed)
    numbers: dict[str, Any] = {"model": str(model_path), "env": env_id, "epsilon": epsilon, **option_statistics(recorded)}
    if kind == "tsne":
        numbers["figure"] = plot_tsne(recorded, out / "tsne.png", seed)
    elif kind == "maze":
        assert recorded[0].walls is not None
        numbers["figure"] = plot_trajectories(
            recorded[:1], recorded[0].walls, out / "maze.png", "oracle maze: instruction requests"
        )
    else:
        assert walls is not None
        numbers["figure"] = plot_trajectories(
            recorded[:drawn], walls, out / "trajectories.png", f"{env_id}: acquisitions", to_map=map_cell
        )
    strict = {k: None if isinstance(v, float) and np.isnan(v) else v for k, v in numbers.items()}  # NaN is not JSON
    write_text(out / f"{kind}.json", json.dumps(strict, indent=2, default=float))
    return numbers
