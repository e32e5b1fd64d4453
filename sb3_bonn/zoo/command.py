"""
``sb3-bonn zoo SCRIPT ...``: rl-zoo3's scripts with BONN and R-PG registered, every flag passed
through to the zoo's own parser.
"""

from __future__ import annotations

import importlib
import itertools
import runpy
import sys
from collections.abc import Sequence

import gymnasium as gym

# The zoo's scripts, as ``module:function``, or a module that runs as a script.
SCRIPTS = {
    "train": "rl_zoo3.train:train",
    "enjoy": "rl_zoo3.enjoy:enjoy",
    "record_video": "rl_zoo3.record_video",
    "plot_train": "rl_zoo3.plots.plot_train:plot_train",
    "all_plots": "rl_zoo3.plots.all_plots:all_plots",
}


def _check_env(argv: Sequence[str]) -> None:
    """An ``--env`` that gymnasium does not know fails here with gymnasium's message (the zoo's
    ``enjoy`` and ``record_video`` would look for a log folder named after it first)."""
    for flag, value in itertools.pairwise(argv):
        if flag == "--env":
            gym.spec(value)


def run(script: str, argv: Sequence[str]) -> None:
    """
    Run one of rl-zoo3's scripts on ``argv`` with BONN and R-PG registered.

    :param script: ``train``, ``enjoy``, ``record_video``, ``plot_train`` or ``all_plots``.
    :param argv: the script's arguments, as the zoo takes them (``--algo bonn --env CartPole-v0 ...``).
    :raises ValueError: for a script the zoo does not have.
    :raises RuntimeError: when rl-zoo3 is not installed (``pip install sb3-bonn[zoo]``).
    """
    if script not in SCRIPTS:
        raise ValueError(f"unknown zoo script {script!r}: choose from {sorted(SCRIPTS)}")
    try:
        from sb3_bonn.zoo.plugin import register
    except ModuleNotFoundError as error:
        if error.name and error.name.split(".")[0] in ("rl_zoo3", "optuna", "seaborn"):
            raise RuntimeError(f"sb3-bonn zoo needs rl-zoo3: pip install 'sb3-bonn[zoo]' ({error})") from error
        raise
    register()
    if script in ("train", "enjoy", "record_video"):
        _check_env(argv)
    module, _, function = SCRIPTS[script].partition(":")
    saved = sys.argv
    sys.argv = [f"sb3-bonn zoo {script}", *argv]
    try:
        if function:
            getattr(importlib.import_module(module), function)()
        else:
            runpy.run_module(module, run_name="__main__")
    finally:
        sys.argv = saved
