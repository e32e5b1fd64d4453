import warnings
from typing import Any

import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

# The networks are tiny: one thread is faster and keeps runs reproducible.
th.set_num_threads(1)
warnings.filterwarnings("ignore", message=".*is out of date.*")


class TanhExtractor(BaseFeaturesExtractor):
    """A features extractor of a vector, ``tanh(W v + b)`` of 3 features: the extractors' path on CartPole."""

    def __init__(self, observation_space: spaces.Box) -> None:
        super().__init__(observation_space, features_dim=3)
        self.net = th.nn.Sequential(th.nn.Linear(observation_space.shape[0], 3), th.nn.Tanh())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.net(observations)


# The policy configurations that the invariant and update tests run over, as (policy alias,
# policy_kwargs), each on every implementation of the rollout step and the update in IMPLEMENTATIONS:
# the fast path (numpy rollout step, hand-written BPTT) and the torch reference. A further
# implementation is one more line there, and every such test runs on it.
IMPLEMENTATIONS: dict[str, dict[str, Any]] = {
    "fast": {"fast": True},
    "reference": {"fast": False},
}
_BONN: dict[str, tuple[str, dict[str, Any]]] = {
    "gru": ("BonnPolicy", {}),
    "linear": ("BonnPolicy", {"option_model": "linear"}),
    "raw-y": ("BonnPolicy", {"n_y": None}),
    "dbonn": ("DiscreteBonnPolicy", {"n_options": 4}),
    "coin": ("BonnPolicy", {"gate": "coin", "gate_rate": 0.3}),
    "periodic": ("BonnPolicy", {"gate": "periodic", "gate_rate": 0.3}),
    "extractors": ("BonnPolicy", {"x_extractor_class": TanhExtractor, "y_extractor_class": TanhExtractor}),
}
_RPG: dict[str, tuple[str, dict[str, Any]]] = {
    "gru": ("GruPolicy", {}),
}


def _with_implementations(configs: dict[str, tuple[str, dict[str, Any]]]) -> dict[str, tuple[str, dict[str, Any]]]:
    return {
        f"{name}-{impl}": (policy, {**kwargs, **flags})
        for name, (policy, kwargs) in configs.items()
        for impl, flags in IMPLEMENTATIONS.items()
    }


BONN_CONFIGS = _with_implementations(_BONN)
RPG_CONFIGS = _with_implementations(_RPG)


@pytest.fixture(autouse=True)
def _seed_torch() -> None:
    th.manual_seed(0)


@pytest.fixture(params=list(BONN_CONFIGS), ids=list(BONN_CONFIGS))
def bonn_config(request: pytest.FixtureRequest) -> tuple[str, dict[str, Any]]:
    """A BONN policy configuration: (policy alias, policy_kwargs)."""
    policy, kwargs = BONN_CONFIGS[request.param]
    return policy, dict(kwargs)


@pytest.fixture(params=[f"bonn-{k}" for k in BONN_CONFIGS] + [f"rpg-{k}" for k in RPG_CONFIGS])
def any_config(request: pytest.FixtureRequest) -> tuple[str, str, dict[str, Any]]:
    """Any policy configuration: (algorithm "bonn" or "rpg", policy alias, policy_kwargs)."""
    algo, key = request.param.split("-", 1)
    policy, kwargs = (BONN_CONFIGS if algo == "bonn" else RPG_CONFIGS)[key]
    return algo, policy, dict(kwargs)
