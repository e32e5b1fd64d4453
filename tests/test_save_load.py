"""
Saving a run between two updates and going on from it in a fresh process: the optimizer's
state, the moving-average baseline, the progress of lambda's schedule and every random state
come back as they were, and the training that goes on after the load ends exactly as the
training that went on without it.
"""

import json
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_bonn.common.checkpoint import random_states, save_checkpoint
from sb3_bonn.zoo import build

TOTAL, HALF = 4_000, 2_000


def run_state(model: Any) -> dict[str, Any]:
    """What a run is made of between two updates, as plain arrays."""
    optimizer = model.policy.optimizer.state_dict()
    return {
        "parameters": [p.detach().numpy().copy() for p in model.policy.parameters()],
        "optimizer": {
            k: {name: v.numpy().copy() if th.is_tensor(v) else v for name, v in s.items()}
            for k, s in optimizer["state"].items()
        },
        "lr": optimizer["param_groups"][0]["lr"],
        "baseline": (model.moving_average.values.copy(), model.moving_average.seen.copy()),
        "cost_reached": getattr(model, "_cost_reached", None),
        "num_timesteps": model.num_timesteps,
        "n_updates": model._n_updates,
    }


def rng_state(model: Any) -> dict[str, Any]:
    states = random_states(model)
    return {"torch": states["torch"].numpy().copy(), "numpy": states["numpy"][1].copy(), "envs": states["envs"]}


class SaveOnce(BaseCallback):
    """Saves the run at the first collection that starts after ``steps`` steps, and records its state then."""

    def __init__(self, path: Path, steps: int) -> None:
        super().__init__()
        self.path, self.steps = path, steps
        self.saved: dict[str, Any] | None = None

    def _on_rollout_start(self) -> None:
        if self.saved is None and self.num_timesteps >= self.steps:
            save_checkpoint(self.model, self.path, 0.0)
            self.saved = {**run_state(self.model), "random": rng_state(self.model)}

    def _on_step(self) -> bool:
        return True


# In the fresh process: the run taken up from the checkpoint, its state when the training
# starts again (after the checkpoint's random states are put back), and at the end.
FRESH_PROCESS = """
import pickle, sys, json
import torch as th
th.set_num_threads(1)
from stable_baselines3.common.callbacks import BaseCallback
from sb3_bonn.common.checkpoint import learn_resumable
from sb3_bonn.zoo import build
sys.path.insert(0, sys.argv[4])
from test_save_load import rng_state, run_state

class AtStart(BaseCallback):
    def _on_training_start(self):
        self.state = {**run_state(self.model), "random": rng_state(self.model)}
    def _on_step(self):
        return True

kwargs, path, total = json.loads(sys.argv[1]), sys.argv[2], int(sys.argv[3])
at_start = AtStart()
model, _ = learn_resumable(build(**kwargs)[0], total, path, every=1e9, callback=at_start)
with open(sys.argv[5], "wb") as f:
    pickle.dump({"start": at_start.state, "end": run_state(model)}, f)
"""


def assert_same(ours: Any, theirs: Any, what: str) -> None:
    if isinstance(ours, dict):
        assert ours.keys() == theirs.keys(), what
        for k in ours:
            assert_same(ours[k], theirs[k], f"{what}.{k}")
    elif isinstance(ours, (list, tuple)):
        assert len(ours) == len(theirs), what
        for i, (a, b) in enumerate(zip(ours, theirs, strict=True)):
            assert_same(a, b, f"{what}[{i}]")
    elif isinstance(ours, np.ndarray):
        np.testing.assert_array_equal(ours, theirs, err_msg=what)
    else:
        assert ours == theirs, what


@pytest.mark.parametrize(
    "kwargs",
    [
        # lambda rising over the first half (the schedule's progress is in the run), action noise
        # (the environments' generators are), Adam (its moments are), the moving average.
        {"algo": "bonn", "env_id": "CartPole-v0", "seed": 5, "epsilon": 0.25, "acquisition_cost": 0.5, "n_envs": 2,
         "overrides": {"cost_warmup": 0.6, "n_episodes": 8}},
        {"algo": "rpg", "env_id": "Rooms2x2-v0", "seed": 6, "epsilon": 0.25, "n_envs": 2,
         "overrides": {"n_episodes": 4, "learning_rate": "lin_0.01"}},
    ],
    ids=["bonn-cartpole", "rpg-rooms"],
)  # fmt: skip
def test_training_on_after_a_load_in_a_fresh_process_equals_training_on(tmp_path: Path, kwargs: dict) -> None:
    path = tmp_path / "run.pkl"
    model, _ = build(**kwargs)
    save = SaveOnce(path, HALF)
    model.learn(TOTAL, callback=save)
    assert save.saved is not None
    assert HALF <= save.saved["num_timesteps"] < TOTAL
    out = tmp_path / "fresh.pkl"
    script = tmp_path / "fresh.py"
    script.write_text(FRESH_PROCESS)
    subprocess.run(
        [sys.executable, str(script), json.dumps(kwargs), str(path), str(TOTAL), str(Path(__file__).parent), str(out)],
        check=True,
        capture_output=True,
    )
    fresh = pickle.loads(out.read_bytes())
    # What the fresh process starts again from is what was saved: parameters, Adam's moments and
    # step counts, the baseline, lambda's progress, torch's, numpy's and the environments' generators.
    assert fresh["start"]["optimizer"], "Adam has moments to restore"
    assert_same(save.saved, fresh["start"], "restored")
    if kwargs["algo"] == "bonn":
        assert 0.0 < save.saved["cost_reached"] < 0.5  # saved in the middle of lambda's warm-up
        assert save.saved["baseline"][1].any()
    # ...and the training that goes on from it ends where the one that never stopped ends.
    assert_same(run_state(model), fresh["end"], "after training on")
    assert fresh["end"]["num_timesteps"] >= TOTAL
