"""sb3_bonn: the Budgeted Option Neural Network for Stable-Baselines3.

Importing the package registers the paper's environments with gymnasium.
"""

import sb3_bonn_envs  # noqa: F401  (registers the environments)
from sb3_bonn.bonn import BONN, BonnPolicy, DiscreteBonnPolicy
from sb3_bonn.common.evaluation import evaluate
from sb3_bonn.common.wrappers import AcquisitionWrapper, ActionNoiseWrapper
from sb3_bonn.rpg import RPG, GruPolicy

__version__ = "0.1.0"

__all__ = [
    "BONN",
    "RPG",
    "AcquisitionWrapper",
    "ActionNoiseWrapper",
    "BonnPolicy",
    "DiscreteBonnPolicy",
    "GruPolicy",
    "__version__",
    "evaluate",
]
