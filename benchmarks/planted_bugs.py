"""
Plant, one at a time, each bug that a review of the suite found no test to catch, in a temporary
copy of the package (never in the working tree), run the tests that should catch it, and write
the table of what failed to ``benchmarks/results/planted_bugs.md``.

Each plant is a small text patch, ``(file, old, new)``: the script stops with an error if an
``old`` string is no longer found exactly once in the code, so that a plant never silently
becomes a no-op when the code moves. Before the plants, the same tests run on the unchanged
copy and must all pass (otherwise a failure would say nothing about the plant).

    nice -n 19 .venv/bin/python benchmarks/planted_bugs.py              # every plant
    nice -n 19 .venv/bin/python benchmarks/planted_bugs.py --only clip  # the plants whose name holds "clip"
    nice -n 19 .venv/bin/python benchmarks/planted_bugs.py --skip save  # all but the plants whose name holds "save"
    .venv/bin/python benchmarks/planted_bugs.py --list                  # the plants, without running them
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "planted_bugs.md"
# The copy: the package, its environments under their import name, the tests and the settings.
COPIED = {
    "sb3_bonn": "sb3_bonn",
    "envs": "sb3_bonn_envs",
    "tests": "tests",
    "benchmarks/hyperparams": "benchmarks/hyperparams",
}
COPIED_FILES = ("setup.cfg", "pyproject.toml")

# The tests that should catch each plant, as pytest's arguments: one configuration of each
# parametrised test is enough to fail, and keeps a plant's run short.
GRAD_Y_REFERENCE = ("tests/test_invariants.py", "-k", "gradient_wrt_y and gru-reference-0")
# The option GRU's chain reads y only at acquisitions: the leak reaches y through the feed-forward option model.
GRAD_Y_FAST = ("tests/test_invariants.py", "-k", "gradient_wrt_y and linear-fast-0")
NOISE_Y = ("tests/test_invariants.py", "-k", "no_output_and_no_gradient and gru-fast-0")
CRITIC = ("tests/test_update.py", "-k", "advantage_is_detached and bonn-gru-fast")
CLIPPED = ("tests/test_update.py", "-k", "clipped_apart and bonn-gru-fast")
RPG_LEARNING = ("tests/test_learning.py::test_rpg_learns_the_discounted_choice_through_a_large_offset",)
BASELINE_ORDER = ("tests/test_update.py", "-k", "read_before")
BONN_LEARNING = ("tests/test_learning.py::test_bonn_learns_when_to_look_and_beats_the_controls_at_its_own_rate",)
ROOMS = ("tests/test_envs.py", "-k", "rooms_walls_and_doors or rooms_doors_land")
MAZE_LIMIT = ("tests/test_envs.py", "tests/test_batched_envs.py", "-k", "maze_time_limit or Maze")
MAZE_INSTRUCTION = ("tests/test_envs.py", "-k", "hand_drawn or instruction")
SAVE_LOAD = ("tests/test_save_load.py", "-k", "bonn-cartpole")


@dataclass(frozen=True)
class Plant:
    """
    One bug: ``new`` in place of ``old`` in ``file`` (a path in the copy), and the tests run on it.

    :param name: a short name (``--only`` matches it).
    :param what: the bug in words.
    :param file: the file changed, as the copy lays it out (``sb3_bonn_envs/`` for ``envs/``).
    :param old: the text replaced, found exactly once.
    :param new: what replaces it.
    :param tests: pytest's arguments: the tests that should catch it.
    """

    name: str
    what: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]


POLICY = "sb3_bonn/bonn/policies.py"
EPISODIC = "sb3_bonn/common/episodic.py"
PLANTS = [
    Plant(
        "y-grad-leak-reference",
        "y leaks into the actor's state through the gradient only (forward values unchanged), torch reference",
        POLICY,
        "        h = th.where(acquired, option, self.actor_gru(x_repr, h_prev))\n",
        "        h = th.where(acquired, option, self.actor_gru(x_repr, h_prev)) + (option - option.detach())\n",
        GRAD_Y_REFERENCE,
    ),
    Plant(
        "y-grad-leak-fast",
        "the same leak in the fast path's hand-written backward (the options get the gradient on every step)",
        "sb3_bonn/common/kernels.py",
        "            d_options[t] = np.where(s[t], g, 0.0)\n",
        "            d_options[t] = g\n",
        GRAD_Y_FAST,
    ),
    Plant(
        "critic-reads-y",
        "the critic reads y on every step, those that do not acquire included",
        POLICY,
        "        values = self.value_net(decision_in.detach()).squeeze(-1)\n",
        "        values = self.value_net(decision_in.detach()).squeeze(-1) + 0.01 * y_repr.sum(-1)\n",
        NOISE_Y,
    ),
    Plant(
        "advantage-not-detached",
        "the value baseline's advantage not detached (the policy loss trains the critic)",
        EPISODIC,
        "- values.detach()\n",
        "- values\n",
        CRITIC,
    ),
    Plant(
        "clip-off",
        "gradient clipping switched off",
        EPISODIC,
        'max_norm = self.max_grad_norm if self.max_grad_norm is not None else float("inf")',
        'max_norm = float("inf")',
        CLIPPED,
    ),
    Plant(
        "maze-limit-single",
        "the maze's time limit one step late (single environment)",
        "sb3_bonn_envs/maze.py",
        "truncated = self.steps >= self.max_steps and not reached",
        "truncated = self.steps > self.max_steps and not reached",
        MAZE_LIMIT,
    ),
    Plant(
        "maze-limit-batched",
        "the maze's time limit one step late (batched environment)",
        "sb3_bonn_envs/maze.py",
        "truncated = (self.steps >= self.maze.max_steps) & ~reached",
        "truncated = (self.steps > self.maze.max_steps) & ~reached",
        MAZE_LIMIT,
    ),
    Plant(
        "own-return-baseline",
        "the moving-average baseline updated before it is read: it includes the episode's own return",
        EPISODIC,
        "            base = self.moving_average(returns.shape[0])[:, None]\n"
        "            self.moving_average.update(returns, mask)\n",
        "            self.moving_average.update(returns, mask)\n"
        "            base = self.moving_average(returns.shape[0])[:, None]\n",
        BASELINE_ORDER,
    ),
    Plant(
        "no-baseline",
        "no baseline (the moving average read as zero)",
        EPISODIC,
        "            base = self.moving_average(returns.shape[0])[:, None]\n",
        "            base = 0.0 * self.moving_average(returns.shape[0])[:, None]\n",
        RPG_LEARNING,
    ),
    Plant(
        "no-discount",
        "no discounting in the returns",
        "sb3_bonn/common/baselines.py",
        "        running = rewards[t] + gamma * running\n        returns[t] = running\n",
        "        running = rewards[t] + running\n        returns[t] = running\n",
        RPG_LEARNING,
    ),
    Plant(
        "rooms-vertical-walls",
        "the rooms' vertical walls open everywhere (a move left or right crosses them on any row)",
        "sb3_bonn_envs/rooms.py",
        "through_door = cell[1] % ROOM == DOOR if dr != 0 else cell[0] % ROOM == DOOR",
        "through_door = cell[1] % ROOM == DOOR if dr != 0 else True",
        ROOMS,
    ),
    Plant(
        "rooms-horizontal-walls",
        "the rooms' horizontal walls open everywhere (a move up or down crosses them on any column)",
        "sb3_bonn_envs/rooms.py",
        "through_door = cell[1] % ROOM == DOOR if dr != 0 else cell[0] % ROOM == DOOR",
        "through_door = True if dr != 0 else cell[0] % ROOM == DOOR",
        ROOMS,
    ),
    Plant(
        "rooms-door-row",
        "the doors of the vertical walls one row off the midpoint",
        "sb3_bonn_envs/rooms.py",
        "through_door = cell[1] % ROOM == DOOR if dr != 0 else cell[0] % ROOM == DOOR",
        "through_door = cell[1] % ROOM == DOOR if dr != 0 else cell[0] % ROOM == DOOR + 1",
        ROOMS,
    ),
    Plant(
        "maze-distances-from-start",
        "the maze's instruction distances measured from the start instead of the goal",
        "sb3_bonn_envs/maze.py",
        "return walls, start, goal, bfs_distances(walls, goal)",
        "return walls, start, goal, bfs_distances(walls, start)",
        MAZE_INSTRUCTION,
    ),
    Plant(
        "maze-distances-doubled",
        "the maze's breadth-first search counts two per step",
        "sb3_bonn_envs/maze.py",
        "                dist[j] = dist[i] + 1\n",
        "                dist[j] = dist[i] + 2\n",
        MAZE_INSTRUCTION,
    ),
    Plant(
        "save-no-optimizer",
        "save/load drops the optimizer's state (Adam starts afresh after a load)",
        EPISODIC,
        "    def _excluded_save_params(self) -> list[str]:\n",
        "    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:\n"
        '        return ["policy"], []\n\n'
        "    def _excluded_save_params(self) -> list[str]:\n",
        SAVE_LOAD,
    ),
    Plant(
        "save-no-baseline",
        "save/load drops the moving-average baseline",
        EPISODIC,
        '"ep_acquisition_buffer"]',
        '"ep_acquisition_buffer", "moving_average"]',
        SAVE_LOAD,
    ),
    Plant(
        "save-no-lambda-progress",
        "save/load drops the progress of lambda's schedule (the highest lambda reached)",
        EPISODIC,
        '"ep_acquisition_buffer"]',
        '"ep_acquisition_buffer", "_cost_reached"]',
        SAVE_LOAD,
    ),
    Plant(
        "learned-gate-is-a-coin",
        "the learned gate replaced by a fair coin (its logit zero): the model never learns when to look",
        POLICY,
        "            return self.acquisition_net(decision_in).squeeze(-1)\n",
        "            return 0.0 * self.acquisition_net(decision_in).squeeze(-1)\n",
        BONN_LEARNING,
    ),
]


def make_copy(where: Path) -> None:
    """The package, its environments (under ``sb3_bonn_envs``), the tests and settings, in ``where``.

    :param where: the copy's folder.
    """
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for source, target in COPIED.items():
        shutil.copytree(ROOT / source, where / target, ignore=ignore)
    for name in COPIED_FILES:
        shutil.copy2(ROOT / name, where / name)


def check_old(plant: Plant, where: Path) -> str:
    """The text of the plant's file in the copy; an ``old`` found other than once is an error.

    :param plant: the plant.
    :param where: the copy's folder.
    """
    text = (where / plant.file).read_text()
    count = text.count(plant.old)
    if count != 1:
        raise SystemExit(f"plant {plant.name!r}: its old text is found {count} times in {plant.file}, not once:\n{plant.old}")
    return text


def apply(plant: Plant, where: Path) -> None:
    """Put the plant into the copy.

    :param plant: the plant.
    :param where: the copy's folder.
    """
    (where / plant.file).write_text(check_old(plant, where).replace(plant.old, plant.new))


def environment(where: Path) -> dict[str, str]:
    """The copy first on the path, for pytest and for the processes the tests start.

    :param where: the copy's folder.
    """
    return {**os.environ, "PYTHONPATH": str(where), "PYTHONDONTWRITEBYTECODE": "1"}


def check_imports_the_copy(where: Path) -> None:
    """Stop unless ``sb3_bonn`` and ``sb3_bonn_envs`` are imported from the copy.

    :param where: the copy's folder.
    """
    code = "import sb3_bonn, sb3_bonn_envs; print(sb3_bonn.__file__); print(sb3_bonn_envs.__file__)"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=where, env=environment(where), check=True, capture_output=True, text=True
    )
    for line in out.stdout.split():
        if not Path(line).resolve().is_relative_to(where.resolve()):
            raise SystemExit(f"the copy is not what gets imported: {line}")


def run_tests(where: Path, tests: tuple[str, ...]) -> tuple[int, list[str], float, str]:
    """pytest on ``tests`` in the copy: its exit code, the tests that failed, the wall time and the output's tail.

    :param where: the copy's folder.
    :param tests: pytest's arguments.
    """
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", *tests],
        cwd=where,
        env=environment(where),
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", out.stdout, flags=re.MULTILINE)
    return out.returncode, failed, wall, "\n".join(out.stdout.splitlines()[-15:])


def short(test_id: str) -> str:
    """``tests/test_x.py::name[param]`` as ``test_x::name[param]``.

    :param test_id: pytest's id of a test.
    """
    return test_id.removeprefix("tests/").replace(".py::", "::")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default=None, help="run only the plants whose name contains one of these (comma-separated)")
    parser.add_argument("--skip", default=None, help="leave out the plants whose name contains one of these (comma-separated)")
    parser.add_argument("--list", action="store_true", help="list the plants and stop")
    parser.add_argument("--no-control", action="store_true", help="skip the run of the tests on the unchanged copy")
    parser.add_argument("--jobs", type=int, default=1, help="plants tested side by side")
    parser.add_argument("--merge", action="store_true", help="keep the rows of the plants not run from the table")
    parser.add_argument("--out", type=Path, default=OUT, help="the Markdown table written")
    args = parser.parse_args()
    only, skip = (None if a is None else a.split(",") for a in (args.only, args.skip))
    plants = [
        p
        for p in PLANTS
        if (only is None or any(w in p.name for w in only)) and (skip is None or not any(w in p.name for w in skip))
    ]
    if not plants:
        raise SystemExit(f"no plant's name contains {args.only!r}")
    if args.list:
        for p in plants:
            print(f"{p.name:28s} {p.file}: {p.what}")
        return
    began = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="planted_") as tmp:
        clean = Path(tmp) / "clean"
        make_copy(clean)
        check_imports_the_copy(clean)
        for p in plants:  # every old text is checked before any test runs
            check_old(p, clean)
        if not args.no_control:
            selections = list(dict.fromkeys(p.tests for p in plants))
            with ThreadPoolExecutor(args.jobs) as pool:
                for tests, (code, failed, wall, tail) in zip(
                    selections, pool.map(lambda t: run_tests(clean, t), selections), strict=True
                ):
                    print(f"control {' '.join(tests)}: exit {code} in {wall:.0f} s", flush=True)
                    if code != 0:
                        raise SystemExit(
                            f"the tests fail on the unchanged copy, the plants would say nothing: {failed}\n{tail}"
                        )

        def one(p: Plant) -> tuple[Plant, list[str], str, float]:
            where = Path(tmp) / p.name
            make_copy(where)
            apply(p, where)
            code, failed, wall, tail = run_tests(where, p.tests)
            shutil.rmtree(where)
            caught = code == 1 and bool(failed)
            status = "yes" if caught else ("no" if code == 0 else f"error (pytest exit {code})")
            print(f"{p.name}: caught {status} in {wall:.0f} s; failed: {len(failed)}", flush=True)
            if not caught:
                print(tail, flush=True)
            return p, failed, status, wall

        # Each plant in its own copy and pytest process: they can run side by side.
        with ThreadPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(one, plants))
    total = time.perf_counter() - began
    write_table(args.out, rows, total, " ".join(sys.argv[1:]), not args.no_control, args.merge)


TABLE_HEAD = "| plant | planted change | file | tests run | failed tests (first 3, of all) | caught | wall |"


def write_table(
    path: Path, rows: list[tuple[Plant, list[str], str, float]], total: float, argv: str, control: bool, merge: bool
) -> None:
    """
    The table of ``rows``; with ``merge``, the rows of the plants not run this time are kept from
    the file, and its earlier runs are listed with this one.

    :param path: the Markdown file written.
    :param rows: each plant run, the tests that failed, whether it was caught and the wall time.
    :param total: the run's wall time in seconds.
    :param argv: the command's arguments, as the table lists the run.
    :param control: whether the control run on the unchanged copy was made.
    :param merge: keep the file's rows of plants not run this time.
    """
    runs, kept = [], {}
    if merge and path.exists():
        text = path.read_text()
        runs = [line for line in text.splitlines() if line.startswith("- `nice")]
        kept = {line.split(" | ")[0].strip("| `"): line for line in text.splitlines() if line.startswith("| `")}
    runs.append(
        f"- `{' '.join(['nice -n 19 .venv/bin/python benchmarks/planted_bugs.py', argv]).strip()}`: "
        f"{total / 60:.1f} min of wall time, {platform.node() or 'this machine'} ({os.cpu_count()} cores, shared), "
        f"Python {platform.python_version()}, {'after' if control else 'without'} the control run on the unchanged copy"
    )
    for p, failed, status, wall in rows:
        shown = ", ".join(f"`{short(t)}`" for t in failed[:3])
        if len(failed) > 3:
            shown += f" (+{len(failed) - 3})"
        tests = "`" + " ".join(short(t) for t in p.tests) + "`"
        kept[p.name] = f"| `{p.name}` | {p.what} | `{p.file}` | {tests} | {shown or '—'} | {status} | {wall:.0f} s |"
    order = [p.name for p in PLANTS]
    lines = [
        "# Planted bugs: the test that catches each",
        "",
        "Each bug planted alone in a temporary copy of the package and the tests that should catch it run",
        "on the copy (`benchmarks/planted_bugs.py`; the plants are its `PLANTS`). The runs:",
        "",
        *runs,
        "",
        TABLE_HEAD,
        "| --- | --- | --- | --- | --- | --- | ---: |",
        *[kept[name] for name in sorted(kept, key=lambda n: order.index(n) if n in order else len(order))],
        "",
    ]
    path.write_text("\n".join(lines))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
