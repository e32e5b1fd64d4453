"""
BONN and R-PG inside rl-zoo3: :func:`register` adds them to the zoo's algorithms, samplers and
converters and gives the zoo an :class:`ExperimentManager` that reads the project's hyperparameter
files, so that ``rl_zoo3.train`` (its flags, its ``logs/<algo>/<env>_<n>/`` layout, its
``EvalCallback``, checkpoints and Optuna tuner), ``enjoy``, ``record_video`` and the plots work
on them. The zoo is an optional dependency (``pip install sb3-bonn[zoo]``): this module imports it.

What the zoo does not know is resolved for the run's setting before the zoo sees the entry
(:meth:`ExperimentManager.read_hyperparameters`): the entry's ``variants``, chosen by the setting
keys ``epsilon``, ``acquisition_cost`` and ``low_level`` (from the entry or ``-params``), which
become environment wrappers or keywords (:func:`setting_to_env`); and the held schedule
``lin_<rate>_from_<fraction>`` (:func:`preprocess_schedules`). Everything else is the zoo's:
``lin_<rate>``, constants, wrapper strings, ``n_envs``, ``n_timesteps``.

Under ``-optimize`` the evaluations that Optuna maximises and prunes on are the budgeted return
of each episode, task reward minus lambda times acquisitions (:class:`BudgetedEvaluation`), and
each trial records the task reward, obs fraction and acquisitions of its last evaluation as user
attributes.
"""

from __future__ import annotations

import sys
import threading
import warnings
from pathlib import Path
from pprint import pprint
from typing import Any

import numpy as np
import optuna
import rl_zoo3.exp_manager
import rl_zoo3.hyperparams_opt
import rl_zoo3.utils
from rl_zoo3.exp_manager import ExperimentManager as ZooExperimentManager
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_bonn.bonn import BONN
from sb3_bonn.bonn.bonn import DEFAULT_ACQUISITION_COST
from sb3_bonn.common.rollout import EpisodeTally, obs_fraction
from sb3_bonn.common.vec_env import BatchedVecMonitor, EnvMaker, GymnasiumVecEnv
from sb3_bonn.rpg import RPG
from sb3_bonn.zoo import (
    DEFAULT_POLICY,
    DEFAULT_TIMESTEPS,
    HYPERPARAMS_DIR,
    apply_variants,
    read_entry,
)
from sb3_bonn.zoo.sampler import convert_params, preprocess_schedules, sample_bonn_params, sample_rpg_params
from sb3_bonn_envs import make_batched

PROJECT_ALGOS = {"bonn": BONN, "rpg": RPG}
SETTING_KEYS = ("epsilon", "acquisition_cost", "low_level")

# Where BONN's acquisition step sits in the zoo's environments: "vec_env", one
# AcquisitionVecEnv around the zoo's VecEnv (a `vec_env_wrapper` entry, the batched step BONN
# puts around a plain VecEnv itself), or "env", an AcquisitionWrapper around each environment
# (an `env_wrapper` entry). Either way the zoo's Monitor sits under it and logs the task reward,
# and enjoy and record_video rebuild it from config.yml.
ACQUISITION_STEP = "vec_env"


def setting_to_env(algo: str, env_id: str, params: dict[str, Any]) -> dict[str, Any]:
    """
    The setting keys of a resolved entry turned into what the zoo knows: ``epsilon`` into the
    environment's own keyword where it has one (the rooms, the maze), otherwise an
    :class:`~sb3_bonn.ActionNoiseWrapper` first in ``env_wrapper``, before the entry's own; for
    BONN, ``acquisition_cost`` and ``low_level`` into the acquisition step, last in
    ``vec_env_wrapper`` (:class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv`) or in ``env_wrapper``
    (:class:`~sb3_bonn.AcquisitionWrapper`), as :data:`ACQUISITION_STEP` says, so that the zoo's
    ``Monitor``, under every wrapper, logs the task reward.

    :param algo: ``"bonn"`` or ``"rpg"``.
    :param env_id: the environment id.
    :param params: the entry after its variants (changed in place).
    :return: ``params``.
    :raises ValueError: for R-PG given an acquisition cost or a ``low_level``.
    """
    epsilon = params.pop("epsilon", 0.0) or 0.0
    wrappers = params.pop("env_wrapper", None) or []
    wrappers = list(wrappers) if isinstance(wrappers, list) else [wrappers]
    if epsilon:
        if EnvMaker(env_id).own_noise:
            params["env_kwargs"] = {**(params.get("env_kwargs") or {}), "epsilon": float(epsilon)}
        else:
            wrappers.insert(0, {"sb3_bonn.ActionNoiseWrapper": {"epsilon": float(epsilon)}})
    if algo == "bonn":
        split = {"acquisition_cost": params.pop("acquisition_cost", DEFAULT_ACQUISITION_COST),
                 "low_level": params.pop("low_level", None)}  # fmt: skip
        if params.get("max_acquisitions") is not None:  # the step enforces the budget, the model knows it
            split["max_acquisitions"] = params["max_acquisitions"]
        if params.get("exclude"):  # the step leaves the keys out, the model checks them
            split["exclude"] = params["exclude"]
        if ACQUISITION_STEP == "vec_env":
            vec_wrappers = params.pop("vec_env_wrapper", None) or []
            vec_wrappers = list(vec_wrappers) if isinstance(vec_wrappers, list) else [vec_wrappers]
            params["vec_env_wrapper"] = [*vec_wrappers, {"sb3_bonn.common.vec_env.AcquisitionVecEnv": split}]
        else:
            wrappers.append({"sb3_bonn.AcquisitionWrapper": split})
    elif "acquisition_cost" in params or "low_level" in params:
        raise ValueError(f"acquisition_cost and low_level are for BONN: {algo} observes everything")
    if wrappers:
        params["env_wrapper"] = wrappers
    return params


def check_storage(storage: str) -> None:
    """
    ``--storage`` opened as the zoo will open it (a ``.log`` path: an Optuna journal file; any
    other string: a database URL), so that a wrong one is told before the first trial.

    :param storage: the flag's value.
    :raises ValueError: for a file that is not an Optuna journal, or a URL Optuna cannot open.
    """
    if storage.endswith(".log"):
        path = Path(storage)
        if path.is_file():  # else a new study's journal
            # Optuna takes an unreadable last line for one that another process is writing, and
            # fails only once a line follows it: every complete line must be a record already.
            lines = path.read_bytes().count(b"\n")
            try:
                records = sum(1 for _ in optuna.storages.journal.JournalFileBackend(storage).read_logs(0))
            except ValueError:  # an unreadable line before others
                records = -1
            if records < lines:
                raise ValueError(f"--storage {storage} is not an Optuna journal file: a line of it is no journal record")
        return
    try:
        optuna.storages.get_storage(storage).get_all_studies()
    except Exception as error:  # Optuna and SQLAlchemy raise many kinds; each means the same here
        raise ValueError(f"--storage {storage} is not a database URL Optuna can open: {error!r}") from error


class BudgetedEvaluation(VecEnvWrapper):
    """
    The evaluation environment of a tuning trial: each finished episode's ``Monitor`` reward
    (what the zoo's ``TrialEvalCallback`` averages, reports and prunes on) becomes its budgeted
    return, the sum of the rewards the acquisition wrapper gives, ``r - lambda * sigma``
    (equation 3); the task reward, acquisitions and length of the episodes of the last
    evaluation are kept for the trial's user attributes. For R-PG the two returns are the same.

    :param venv: the evaluation environment, its ``Monitor`` under the acquisition wrapper.
    :param n_eval_episodes: the episodes of one evaluation, counted per environment as
        ``evaluate_policy`` counts them.
    """

    def __init__(self, venv: VecEnv, n_eval_episodes: int) -> None:
        super().__init__(venv)
        self.targets = [(n_eval_episodes + i) // venv.num_envs for i in range(venv.num_envs)]
        self._start()

    def _start(self) -> None:
        self.tally = EpisodeTally(self.num_envs)
        self.budgeted = np.zeros(self.num_envs)
        self.episodes: list[list[tuple[float, float, float, int]]] = [[] for _ in range(self.num_envs)]

    def reset(self) -> VecEnvObs:
        self._start()  # evaluate_policy resets at the start of each evaluation
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        task_rewards = [info.get("task_reward", r) for info, r in zip(infos, rewards, strict=True)]
        self.tally.add(slice(None), task_rewards, [info.get("acquired", 1) for info in infos])
        self.budgeted += rewards
        for i in np.flatnonzero(dones):
            task, acquired, length = self.tally.close(i)
            self.episodes[i].append((float(self.budgeted[i]), task, acquired, length))
            if "episode" in infos[i]:
                infos[i]["episode"] = {**infos[i]["episode"], "r": float(self.budgeted[i])}
            self.budgeted[i] = 0.0
        return obs, rewards, dones, infos

    def last_evaluation(self) -> dict[str, float] | None:
        """The budgeted return, task reward, obs fraction and acquisitions of the last evaluation's episodes."""
        episodes = [e for per_env, n in zip(self.episodes, self.targets, strict=True) for e in per_env[:n]]
        if not episodes:
            return None
        budgeted, task, acquired, lengths = (np.array(column) for column in zip(*episodes, strict=True))
        return {
            "budgeted_return": float(budgeted.mean()),
            "task_reward": float(task.mean()),
            "obs_fraction": obs_fraction(acquired, lengths),
            "acquisitions": float(acquired.mean()),
        }


class ExperimentManager(ZooExperimentManager):
    """
    rl-zoo3's ``ExperimentManager``, reading BONN's and R-PG's entries from the project's files
    (``benchmarks/hyperparams/<algo>.yml`` unless ``-conf`` names another) resolved for the run's
    setting, and tuning them on the budgeted return. Other algorithms go through unchanged.

    :param args: the zoo's parsed arguments.
    :param algo: the algorithm's key.
    :param env_id: the environment id.
    :param log_folder: the zoo's log folder.
    :param kwargs: the other arguments of the zoo's ``ExperimentManager``.
    """

    def __init__(self, args: Any, algo: str, env_id: str, log_folder: str, *rest: Any, **kwargs: Any) -> None:
        if algo in PROJECT_ALGOS and not kwargs.get("config"):
            kwargs["config"] = str(HYPERPARAMS_DIR / f"{algo}.yml")
        super().__init__(args, algo, env_id, log_folder, *rest, **kwargs)
        # Per Optuna thread: the trial's evaluation environment, and the batched VecEnv being built.
        self._trial_local = threading.local()
        if self.optimize_hyperparameters and self.storage is not None:
            check_storage(self.storage)

    @property
    def _ours(self) -> bool:
        return self.algo in PROJECT_ALGOS

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """
        The entry resolved for the setting: variants by the setting (from the entry and
        ``-params``), then a study's trial (``--trial-id``), then ``-params``, over them; the setting
        keys turned into wrappers (:func:`setting_to_env`); ``policy`` and ``n_timesteps``
        defaulted as ``sb3-bonn train`` defaults them. The ``config.yml`` the zoo saves is this.
        """
        if not self._ours:
            return super().read_hyperparameters()
        print(f"Loading hyperparameters from: {self.config}")
        entry = read_entry(self.algo, self.env_name.gym_id, self.config)
        custom = dict(self.custom_hyperparams or {})
        if self.storage and self.study_name and self.trial_id is not None:
            print("Loading from Optuna study...")
            custom = {**self.load_trial(self.storage, self.study_name, self.trial_id), **custom}
        env_kwargs = dict(self.env_kwargs)  # --env-kwargs: an epsilon there is the setting's too
        setting = {k: custom.get(k, entry.get(k)) for k in SETTING_KEYS}
        setting["epsilon"] = setting["epsilon"] or env_kwargs.pop("epsilon", 0.0)
        params = apply_variants(entry, where=f"the {self.env_name.gym_id} entry of {self.config}", **setting)
        params.update(custom)
        params["epsilon"] = setting["epsilon"]
        params.setdefault("policy", DEFAULT_POLICY[self.algo])
        params.setdefault("n_timesteps", DEFAULT_TIMESTEPS)
        params = setting_to_env(self.algo, self.env_name.gym_id, params)
        params["env_kwargs"] = {**params.get("env_kwargs", {}), **env_kwargs}  # the command line's over the entry's
        self.env_kwargs = params["env_kwargs"]
        if self._eval_env_kwargs_args is None:
            self.eval_env_kwargs = self.env_kwargs
        if not params["env_kwargs"]:
            del params["env_kwargs"]
        saved = dict(sorted(params.items()))
        print(f"Hyperparameters for {self.algo} on {self.env_name.gym_id}, {setting}:")
        pprint(saved)
        return params, saved

    def _preprocess_schedules(self, hyperparams: dict[str, Any]) -> dict[str, Any]:  # type: ignore[override]
        if not self._ours:
            return super()._preprocess_schedules(hyperparams)
        return preprocess_schedules(hyperparams)

    @property
    def vec_env_class(self) -> Any:
        """The zoo's ``VecEnv`` class, or the batched environment :meth:`create_envs` is building (per thread)."""
        local = getattr(self, "_trial_local", None)
        return getattr(local, "vec_env_class", None) or self._vec_env_class

    @vec_env_class.setter
    def vec_env_class(self, value: Any) -> None:
        self._vec_env_class = value

    def _batched(self, n_envs: int, eval_env: bool, no_log: bool) -> Any:
        """
        What ``make_vec_env`` takes as its ``vec_env_cls`` to build the batched form of the
        environment (``sb3_bonn_envs.make_batched``) in place of a ``DummyVecEnv`` of single
        ones, as ``sb3-bonn train`` does; ``None`` where the zoo's own ``VecEnv`` stays: another
        algorithm, an environment with no batched form, an ``env_wrapper`` (it wraps single
        environments) or ``--vec-env subproc``.
        """
        if not self._ours or self.env_wrapper is not None or self._vec_env_class is not DummyVecEnv:
            return None
        vector = make_batched(self.env_name.gym_id, n_envs, **(self.eval_env_kwargs if eval_env else self.env_kwargs))
        if vector is None:
            return None
        log_dir = None if eval_env or no_log else self.save_path
        # One monitor file for all the copies, where the zoo writes one per copy: plot_train and
        # SB3's load_results read every *.monitor.csv of the folder.
        filename = None if log_dir is None else str(Path(log_dir) / "0")
        monitor_kwargs = self.monitor_kwargs

        def batched_vec_env(env_fns: list[Any], **_: Any) -> VecEnv:
            # The zoo's env_fns (single environments with their Monitor) are never called.
            return BatchedVecMonitor(GymnasiumVecEnv(vector), filename=filename, **monitor_kwargs)

        return batched_vec_env

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        self._trial_local.vec_env_class = self._batched(n_envs, eval_env, no_log)
        try:
            env = super().create_envs(n_envs, eval_env, no_log)
        finally:
            self._trial_local.vec_env_class = None
        if self._ours and self.optimize_hyperparameters and eval_env:
            env = BudgetedEvaluation(env, self.n_eval_episodes)
            self._trial_local.eval_env = env
        return env

    def objective(self, trial: optuna.Trial) -> float:
        """
        The zoo's trial, its last evaluation recorded as user attributes; a sampled setting the
        constructor refuses is said as such.

        :param trial: the Optuna trial.
        :return: the budgeted return of the trial's last evaluation.
        """
        if not self._ours:
            return super().objective(trial)
        self._trial_local.eval_env = None
        try:
            with warnings.catch_warnings():
                # EvalCallback's warning that the evaluation environment is of another type than the
                # training's: it is, by the wrapper that makes its returns budgeted.
                warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
                return super().objective(trial)
        except (ValueError, TypeError) as error:
            # The zoo turns errors raised while learning into pruned trials: what comes out here
            # was raised by the constructor, before the trial trained.
            raise ValueError(
                f"trial {trial.number}: {PROJECT_ALGOS[self.algo].__name__} refuses the sampled hyperparameters "
                f"{trial.params}: {error}"
            ) from error
        finally:
            evaluation = self._trial_local.eval_env and self._trial_local.eval_env.last_evaluation()
            for key, value in (evaluation or {}).items():
                trial.set_user_attr(key, value)


_registered = False


def register() -> None:
    """
    Add BONN and R-PG to rl-zoo3 (``ALGOS``, ``HYPERPARAMS_SAMPLER``, ``HYPERPARAMS_CONVERTER``)
    and put :class:`ExperimentManager` where the zoo's scripts take theirs from. Idempotent.
    """
    global _registered
    if _registered:
        return
    rl_zoo3.utils.ALGOS.update(PROJECT_ALGOS)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER.update(bonn=sample_bonn_params, rpg=sample_rpg_params)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER.update(bonn=convert_params, rpg=convert_params)
    rl_zoo3.exp_manager.ExperimentManager = ExperimentManager  # type: ignore[misc]
    for name in ("rl_zoo3.train", "rl_zoo3.enjoy", "rl_zoo3.record_video"):
        module = sys.modules.get(name)
        if module is not None and hasattr(module, "ExperimentManager"):
            module.ExperimentManager = ExperimentManager  # type: ignore[attr-defined]
    _registered = True


# One line of a .pth file: it registers the plugin in a Python started as rl-zoo3 (``python -m
# rl_zoo3.train``, ``python -m rl_zoo3.cli``, the ``rl_zoo3`` script) and costs any other a string test.
PTH_LINE = (
    "import os, sys; exec('try:\\n import sb3_bonn.zoo.plugin as p\\nexcept ImportError:\\n pass\\nelse:\\n p.register()')"
    " if any(os.path.basename(a).split('.')[0] == 'rl_zoo3' for a in getattr(sys, 'orig_argv', [])[1:3]) else None\n"
)
PTH_NAME = "sb3_bonn_zoo.pth"


def install_pth(site_packages: str | Path | None = None) -> Path:
    """
    Write the ``.pth`` file that lets a plain ``python -m rl_zoo3.train --algo bonn ...`` find
    BONN and R-PG (the zoo builds its ``--algo`` choices before it imports anything it is told to).

    :param site_packages: where (default: this environment's ``purelib``).
    :return: the file written.
    """
    import sysconfig

    folder = Path(site_packages) if site_packages is not None else Path(sysconfig.get_paths()["purelib"])
    path = folder / PTH_NAME
    path.write_text(PTH_LINE)
    return path
