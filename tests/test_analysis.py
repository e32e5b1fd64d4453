import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_bonn import BONN
from sb3_bonn.analysis import (
    Episode,
    Step,
    goal_direction,
    knn_accuracy,
    option_statistics,
    plot_trajectories,
    record_episodes,
    rooms_walls,
)
from sb3_bonn.cli import main
from sb3_bonn_envs import OracleMazeEnv, RoomsEnv, maze_request_limit
from sb3_bonn_envs.maze import cell_kind, plan
from sb3_bonn_envs.rooms import map_cell

RIGHT, DOWN = 3, 1


def assert_drawn(png: Path) -> None:
    """The file is a PNG with a figure drawn on it: many colours, not a blank canvas."""
    from matplotlib.image import imread

    image = imread(png)
    assert image.ndim == 3
    assert image.shape[0] >= 100
    assert image.shape[1] >= 100
    colours = np.unique(image.reshape(-1, image.shape[2]).round(2), axis=0)
    assert len(colours) > 10
    background = (image[..., :3] > 0.99).all(-1).mean()
    assert background < 0.95  # something covers at least 5% of the canvas


def scripted_rooms_episode(actions: list[int], acquire) -> Episode:
    """Play ``actions`` in the 2 x 2 rooms; ``acquire(t, room_changed)`` says where y is acquired."""
    env = RoomsEnv(k=2)
    _, info = env.reset(seed=0)
    env.goal = (9, 9)
    episode, room = Episode(start=info["cell"]), None
    for t, a in enumerate(actions):
        changed = info["room"] != room  # the room the agent decides in is new
        room = info["room"]
        _, reward, _terminated, _, next_info = env.step(a)
        episode.steps.append(Step(cell=next_info["cell"], room=info["room"], goal=env.goal,
                                  acquired=acquire(t, changed), option_index=-1, option=None))  # fmt: skip
        episode.reward += reward
        info = next_info
    return episode


def test_room_entry_policy_takes_one_acquisition_per_room() -> None:
    # Right along row 2 into the next room, then down through the door into the room below.
    actions = [DOWN, DOWN, RIGHT, RIGHT, RIGHT, RIGHT, RIGHT, RIGHT, RIGHT, DOWN, DOWN, DOWN, RIGHT]
    episode = scripted_rooms_episode(actions, lambda t, changed: changed)
    rooms = [s.room for s in episode.steps]
    assert len(dict.fromkeys(rooms)) == 3  # three rooms visited
    stats = option_statistics([episode])
    assert stats["acquisitions_per_room_entered"] == 1.0
    assert stats["acquisitions"] == 3
    # Options last from one acquisition to the next: counted by hand from the room sequence.
    entries = [t for t, r in enumerate(rooms) if t == 0 or r != rooms[t - 1]]
    expected = np.diff([*entries, len(rooms)])
    assert stats["mean_option_length"] == pytest.approx(expected.mean())
    twice = scripted_rooms_episode(actions, lambda t, changed: changed or t == 1)
    assert option_statistics([twice])["acquisitions_per_room_entered"] == pytest.approx(4 / 3)


def test_maze_statistics_of_the_minimal_asker() -> None:
    # Ask at the start unless it is a dead end, then at every junction: the agent of
    # maze_request_limit, played step by step here and counted by option_statistics.
    env, episodes = OracleMazeEnv(size=5), []
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        episode, done = Episode(start=info["cell"], walls=env.walls.copy()), False
        ask = cell_kind(env.walls, env.cell) != "dead end"
        while not done:
            where = info
            obs, _reward, terminated, truncated, info = env.step(int(np.argmax(obs["instruction"])))
            episode.steps.append(Step(cell=info["cell"], room=None, goal=env.goal, acquired=ask,
                                      option_index=-1, option=None, junction=where["junction"]))  # fmt: skip
            ask, done = info["junction"], terminated or truncated
        episode.success, episode.planner_calls = terminated, info["planner_calls"]
        episodes.append(episode)
    stats = option_statistics(episodes)
    limit = maze_request_limit(size=5, episodes=20, seed=0)
    assert stats["acquisitions_per_step"] == pytest.approx(limit["requests_per_step"])
    per_episode = [sum(s.acquired for s in e.steps) / len(e.steps) for e in episodes]
    assert stats["obs_fraction"] == pytest.approx(np.mean(per_episode))
    assert stats["obs_fraction"] != pytest.approx(stats["acquisitions_per_step"])  # the episodes' lengths differ
    assert stats["share_of_acquisitions_at_junctions"] == pytest.approx(limit["share_at_junctions"])
    assert stats["request_rate_junction"] == 1.0
    assert stats["request_rate_corridor"] == stats["request_rate_bend"] == 0.0
    assert np.isnan(stats["request_rate_dead_end"])  # a shortest path leaves a dead end only at its start
    n_starts = sum(cell_kind(e.walls, e.start) != "dead end" for e in episodes)
    assert stats["share_of_requests_start"] == pytest.approx(n_starts / stats["acquisitions"])
    assert stats["success_rate"] == 1.0
    assert stats["planner_calls_per_episode"] == pytest.approx(np.mean([len(e.steps) for e in episodes]))
    assert stats["acquisitions_per_episode"] == stats["acquisitions"] / 20
    assert "alone_right_bend" not in stats  # scripted steps carry no actor to ask


def test_recorded_steps_describe_where_the_agent_chose() -> None:
    model = BONN("BonnPolicy", "OracleMaze-v0", acquisition_cost=1.0, low_level=["surroundings"], seed=0)
    episodes = record_episodes(model, gym.make("OracleMaze-v0", size=3, max_steps=30), n_episodes=4, seed=0)
    env = OracleMazeEnv(size=3)
    checked = 0
    for episode in episodes:
        assert episode.walls is not None
        env.walls = episode.walls
        path = [episode.start] + [s.cell for s in episode.steps]
        for before, after, step in zip(path, path[1:], episode.steps, strict=False):
            assert step.junction == env.is_junction(before)  # the cell it chose in, not the next one
            assert abs(after[0] - before[0]) + abs(after[1] - before[1]) <= 1
            checked += step.junction != env.is_junction(after)
    assert checked > 0  # the two readings differ on some steps: the test can tell them apart


def test_alone_right_is_the_actor_without_the_instruction() -> None:
    # An actor that always goes up (action 0) whatever it is told: without the instruction it is
    # right exactly where the planner says up.
    model = BONN("BonnPolicy", "OracleMaze-v0", acquisition_cost=1.0, low_level=["surroundings"], seed=0)
    th.nn.init.zeros_(model.policy.action_net.weight)
    with th.no_grad():
        model.policy.action_net.bias.copy_(th.tensor([30.0, 0.0, 0.0, 0.0]))
    episodes = record_episodes(model, gym.make("OracleMaze-v0", size=3, max_steps=20), n_episodes=3, seed=2)
    told_up, by_kind = 0, {}
    for episode in episodes:
        path = [episode.start] + [s.cell for s in episode.steps]
        for t, (before, step) in enumerate(zip(path, episode.steps, strict=False)):
            up = plan(episode.walls, before, step.goal) == 0
            told_up += up
            assert step.alone_right == pytest.approx(float(up), abs=1e-6)
            by_kind.setdefault("start" if t == 0 else cell_kind(episode.walls, before), []).append(step.alone_right)
    assert 0 < told_up < sum(len(e.steps) for e in episodes)
    stats = option_statistics(episodes)
    for kind, values in by_kind.items():
        assert stats[f"alone_right_{kind.replace(' ', '_')}"] == pytest.approx(np.mean(values))


def test_goal_direction() -> None:
    step = Step(cell=(2, 2), room=(0, 0), goal=(12, 3), acquired=True, option_index=-1, option=None)
    assert goal_direction(step) == "S"
    assert goal_direction(Step((2, 2), (1, 1), (1, 13), True, -1, None)) == "NE"
    assert goal_direction(Step((2, 2), (0, 0), (4, 4), True, -1, None)) == "here"


def test_trajectory_figure_marks_every_acquisition(tmp_path: Path) -> None:
    model = BONN("BonnPolicy", "Rooms2x2-v0", acquisition_cost=1.0, low_level=["position"], seed=0)
    env = gym.make("Rooms2x2-v0", max_episode_steps=40)
    episodes = record_episodes(model, env, n_episodes=3, seed=1)
    assert len(episodes) == 3
    assert all(1 <= len(e.steps) <= 40 for e in episodes)
    acquisitions = sum(s.acquired for e in episodes for s in e.steps)
    assert all(s.option is not None for e in episodes for s in e.steps if s.acquired)
    drawn = plot_trajectories(episodes, rooms_walls(2), tmp_path / "t.png", "test", to_map=map_cell)
    assert drawn["marked_points"] == acquisitions
    assert_drawn(tmp_path / "t.png")
    walls = rooms_walls(2)
    assert not walls[map_cell((0, 0))]
    assert not walls[map_cell((9, 9))]


def test_analyze_command_writes_figure_and_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = BONN("DiscreteBonnPolicy", "Rooms2x2-v0", acquisition_cost=1.0, seed=0, n_episodes=4)
    model.learn(500)
    path = tmp_path / "dbonn.zip"
    model.save(path)
    main(["analyze", "trajectories", str(path), "--env", "Rooms2x2-v0", "--episodes", "3", "--drawn", "2",
          "--out", str(tmp_path)])  # fmt: skip
    numbers = json.loads((tmp_path / "trajectories.json").read_text())
    # The numbers are over the 3 episodes recorded, the figure marks the acquisitions of the first 2.
    again = record_episodes(BONN.load(path), "Rooms2x2-v0", n_episodes=3, seed=0)
    assert numbers["acquisitions"] == sum(s.acquired for e in again for s in e.steps)
    assert numbers["figure"] == {"episodes": 2, "marked_points": sum(s.acquired for e in again[:2] for s in e.steps)}
    assert_drawn(tmp_path / "trajectories.png")
    capsys.readouterr()
    with pytest.raises(SystemExit):  # refused before any episode is recorded or any file written
        main(["analyze", "trajectories", str(path), "--env", "OracleMaze-v0", "--out", str(tmp_path / "maze")])
    assert "OracleMaze-v0 is not a rooms environment" in capsys.readouterr().err
    for kind, env_id, message in (
        ("tsne", "OracleMaze-v0", "not a rooms environment"),
        ("maze", "Rooms2x2-v0", "not the oracle maze"),
    ):
        with pytest.raises(SystemExit):
            main(["analyze", kind, str(path), "--env", env_id, "--out", str(tmp_path / "maze")])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "maze").exists()
    main(["analyze", "tsne", str(path), "--env", "Rooms2x2-v0", "--episodes", "6", "--out", str(tmp_path)])
    tsne = json.loads((tmp_path / "tsne.json").read_text())
    assert tsne["figure"]["points"] == tsne["acquisitions"]
    assert tsne["figure"]["goal_direction_majority_share"] == max(tsne["figure"]["labels"].values()) / tsne["acquisitions"]
    capsys.readouterr()


def test_analyze_maze_writes_its_figure_and_numbers(tmp_path: Path) -> None:
    model = BONN("BonnPolicy", "OracleMaze-v0", acquisition_cost=1.0, low_level=["surroundings"], seed=0,
                 policy_kwargs=dict(n_x=10, n_y=None, n_gru=5))  # fmt: skip
    model.save(tmp_path / "maze.zip")
    main(["analyze", "maze", str(tmp_path / "maze.zip"), "--episodes", "2", "--out", str(tmp_path)])
    numbers = json.loads((tmp_path / "maze.json").read_text())
    again = record_episodes(BONN.load(tmp_path / "maze.zip"), "OracleMaze-v0", n_episodes=2, seed=0)
    assert numbers["episodes"] == 2
    assert numbers["acquisitions"] == sum(s.acquired for e in again for s in e.steps)
    # One maze drawn (each episode has its own), with its requests marked.
    assert numbers["figure"] == {"episodes": 1, "marked_points": sum(s.acquired for s in again[0].steps)}
    assert numbers["success_rate"] == np.mean([e.success for e in again])
    assert_drawn(tmp_path / "maze.png")


def test_knn_accuracy_by_hand() -> None:
    # Two tight clusters, one label each: every point's neighbours share its label.
    clusters = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [5.0, 5.0], [5.1, 5.0], [5.0, 5.1]])
    assert knn_accuracy(clusters, ["a", "a", "a", "b", "b", "b"], k=2) == 1.0
    # On a line 0, 1, 2, 10 labelled a, a, b, b with k = 1: 0 -> 1 (a, right), 1 -> 0 or 2 (the
    # stable sort takes 0: a, right), 2 -> 1 (a, wrong), 10 -> 2 (b, right).
    line = np.array([[0.0], [1.0], [2.0], [10.0]])
    assert knn_accuracy(line, ["a", "a", "b", "b"], k=1) == 0.75
    # k = 3: every point hears the three others, two of the other label for 0 and 1 (b, b), and
    # for 2 and 10 (a, a): all wrong.
    assert knn_accuracy(line, ["a", "a", "b", "b"], k=3) == 0.0
    with pytest.raises(ValueError, match="as many labels"):
        knn_accuracy(line, ["a"], k=1)
