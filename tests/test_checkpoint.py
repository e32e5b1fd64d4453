from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_bonn import BONN
from sb3_bonn.benchmarks.runs import RunSpec, execute
from sb3_bonn.common.checkpoint import UpdateCheckpoint, _get, env_generators, learn_resumable
from sb3_bonn.common.vec_env import EnvMaker
from sb3_bonn.zoo import build

STEPS = 6_000


class StopAt(BaseCallback):
    """Stops the training in the middle of a collection once ``steps`` steps are done: a killed run."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps

    def _on_step(self) -> bool:
        return self.num_timesteps < self.steps


def parameters(model: th.nn.Module) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in model.parameters()]


@pytest.mark.parametrize(("algo", "env", "cost"), [("bonn", "CartPole-v0", 0.5), ("rpg", "Rooms2x2-v0", None)])
def test_a_run_stopped_and_resumed_ends_as_the_unbroken_run(tmp_path: Path, algo: str, env: str, cost: float | None) -> None:
    # Action noise, so that the environments' own generators are in the run's state too.
    kwargs = {"algo": algo, "env_id": env, "seed": 3, "epsilon": 0.25, "acquisition_cost": cost, "n_envs": 4}
    unbroken, _ = build(**kwargs)
    unbroken.learn(STEPS)
    path = tmp_path / "run.pkl"
    stopped, _ = build(**kwargs)
    # A checkpoint at every update; the run is killed in the middle of a collection.
    saves: list[Path] = []
    learn_resumable(stopped, STEPS, path, every=1e-9, callback=StopAt(STEPS // 2), on_save=saves.append)
    assert path.exists()
    assert set(saves) == {path}  # each save handed on (a sweep gives it to Ray Tune)
    assert 0 < stopped.num_timesteps < STEPS
    fresh, _ = build(**kwargs)
    resumed, before = learn_resumable(fresh, STEPS, path, every=1e-9)
    assert resumed is not fresh
    assert before > 0.0
    assert resumed.num_timesteps == unbroken.num_timesteps
    assert resumed._n_updates == unbroken._n_updates
    for theirs, ours in zip(parameters(unbroken.policy), parameters(resumed.policy), strict=True):
        np.testing.assert_array_equal(theirs, ours)
    np.testing.assert_array_equal(unbroken.moving_average.values, resumed.moving_average.values)


def test_the_generators_of_the_environments_are_found_by_path() -> None:
    model = BONN("BonnPolicy", make_vec_env(EnvMaker("CartPole-v0", 0.25), n_envs=2, seed=0), seed=0)
    model.env.reset()
    slots = env_generators(model.env)
    # Each copy's own environment and its action space, under the same paths in both copies.
    assert {p.replace("envs[1]", "envs[0]") for p in slots} == {p for p in slots if p.startswith("envs[0]")}
    assert any(p.endswith("._np_random") and "action_space" in p for p in slots)
    owners = {id(_get(slot)) for slot in slots.values() if _get(slot) is not None}
    assert len(owners) >= 2
    # A batched environment: a generator of each copy's own, under the same paths in a second one built alike.
    batched, _ = build("bonn", "CartPole-v0", seed=0, epsilon=0.25, n_envs=3)
    batched.env.reset()
    slots = env_generators(batched.env)
    copies = {id(_get(slot)) for slot in slots.values() if isinstance(_get(slot), np.random.Generator)}
    assert len(copies) >= 3
    other, _ = build("bonn", "CartPole-v0", seed=1, epsilon=0.25, n_envs=3)
    other.env.reset()
    assert set(env_generators(other.env)) == set(slots)


def test_a_recurrent_ppo_run_is_not_checkpointed(tmp_path: Path) -> None:
    model, _ = build("recurrent_ppo", "CartPole-v1", seed=0, n_envs=1, overrides={"n_steps": 16, "batch_size": 16})
    with pytest.raises(TypeError, match="RecurrentPPO keeps episodes across updates"):
        model.learn(16, callback=UpdateCheckpoint(tmp_path / "run.pkl"))
    with pytest.raises(ValueError, match="every must be > 0 seconds"):
        UpdateCheckpoint(tmp_path / "run.pkl", every=0.0)
    # The sweep's run trains it from the start, and writes no checkpoint.
    spec = RunSpec("CartPole-v1", "recurrent_ppo", 0, timesteps=64)
    row = execute(spec, None, None, tmp_path / "ppo.pkl")
    assert row["timesteps"] >= 64
    assert not (tmp_path / "ppo.pkl").exists()


def test_a_sweeps_run_writes_its_progress_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # What Ray passes on to the sweep's output: the run's steps, reward, obs and its time so far.
    spec = RunSpec("CartPole-v1", "bonn", 0, acquisition_cost=0.5, timesteps=64)
    row = execute(spec, None, None, tmp_path / "bonn.pkl")
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith(spec.run_name)]
    assert lines, "no progress line"
    assert f"{row['timesteps']:,}/" in lines[-1] and " obs " in lines[-1] and "so far" in lines[-1]
