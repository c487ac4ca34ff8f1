"""Random planning problems of the bench families, written as bench problem JSON files.

Each problem is a work cell of box obstacles (m, rad, in ``base_link``) and a start and
goal joint vector (rad) of the UR5 (``bench/README.md`` gives the schema and the
families).  Problem ``i`` of ``generate(family, count, seed, ...)`` is drawn from
``default_rng`` of the i-th child of ``np.random.SeedSequence(seed)`` alone, so it is the
same whatever ``count`` is and whichever other problems are made.

Every problem is checked, on the values written to the file (obstacles rounded to
10 um, joints to 1e-6 rad), under the unpadded URDF collision meshes:

* start and goal are inside the joint limits and collision-free;
* both are at least :data:`OBSTACLE_CLEARANCE` from every obstacle (exact coal distance
  of the moving links, :class:`~urrrt.collision.clearance.ObstacleClearance`) and at
  least :data:`SELF_CLEARANCE` from self-contact;
* at both, no link, tool or obstacle lies wholly inside another's closed solid
  (:func:`~urrrt.collision.containment.contained`: the surfaces are apart, so the checks
  above pass, but no motion reaches or leaves such a configuration);
* the straight joint-space segment from start to goal collides (checked every
  :data:`SEGMENT_STEP` rad), so start and goal differ and no problem is trivial.

A problem is **not** proven solvable: no path is searched for while generating.  The
parameters of every family (obstacle counts and size ranges) are in ``docs/scale.md``.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from urrrt.bench.families import BUILDERS, FAMILIES, Candidates
from urrrt.collision.clearance import ObstacleClearance
from urrrt.collision.containment import contained
from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box
from urrrt.errors import SceneError, UrrrtError
from urrrt.io.files import atomic_write_text
from urrrt.io.problems import Problem
from urrrt.kinematics.robot import Robot

log = logging.getLogger(__name__)

__all__ = ["FAMILIES", "generate", "generate_problem", "problem_json", "problem_name",
           "problem_rng"]

#: Smallest exact distance of the moving links to every obstacle at start and goal, m.
OBSTACLE_CLEARANCE = 0.02
#: Smallest exact distance between the links (self pairs) at start and goal, m.
SELF_CLEARANCE = 0.01
#: Step at which the straight start -> goal segment is checked for a collision, rad.
SEGMENT_STEP = 0.01
#: The robot the families are sized for, and the frame the file names.
ROBOT = "ur5"
FRAME = "base_link of example-robot-data ur5_robot.urdf"

#: Attempts before a problem is given up: scenes, start/goal pairs per scene, and
#: sampled poses (or joint vectors) per configuration.
SCENE_ATTEMPTS, PAIR_ATTEMPTS, CONFIG_ATTEMPTS = 30, 8, 60


# ----------------------------------------------------------------------- checking
def windings(Q: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
    """The same arm poses (k, 6) rad on the joint windings a problem should use.

    * Shoulder lift in [-3 pi / 2, pi / 2): the floor blocks the upper arm pointing down
      (about 0.3 to 2.9 rad), so a lift beyond it could not reach one before it;
    * with ``near`` (6,) rad: joints 1, 4, 5 and 6 (limits +-2 pi) at the turn nearest
      ``near``, so a goal does not ask for a needless full turn of a joint.
    """
    Q = np.array(Q, dtype=float)
    two_pi = 2 * math.pi
    Q[:, 1] = np.mod(Q[:, 1] + 1.5 * math.pi, two_pi) - 1.5 * math.pi
    if near is not None:
        for j in (0, 3, 4, 5):
            Q[:, j] = near[j] + np.remainder(Q[:, j] - near[j] + math.pi, two_pi) - math.pi
            Q[:, j] -= two_pi * np.trunc(Q[:, j] / two_pi)  # back inside +-2 pi
    return Q


class _Judge:
    """The guarantees of one scene: exact checks on the unpadded meshes."""

    def __init__(self, robot: Robot, obstacles: tuple[Box, ...]) -> None:
        self.scene = Scene(robot, obstacles, 0.0)
        # the margin as coal's security margin: a cheap first filter of the exact distance
        self._margin = Scene(robot, obstacles, OBSTACLE_CLEARANCE)
        self._distance = ObstacleClearance(self.scene)

    def free(self, q: np.ndarray) -> bool:
        """q is in the limits, collision-free, >= OBSTACLE_CLEARANCE from every obstacle
        and >= SELF_CLEARANCE from self-contact (all exact), and no solid lies inside
        another (:func:`~urrrt.collision.containment.contained`)."""
        if not self._margin.is_valid(q) or not self.scene.is_valid(q):
            return False
        return (self._distance(q)[0] >= OBSTACLE_CLEARANCE
                and self.scene.clearance(q).distance >= SELF_CLEARANCE
                and not contained(self.scene, q))

    def segment_collides(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        return not self.scene.dense_check(np.array([q_a, q_b]), step=SEGMENT_STEP).ok

    def draw(self, sampler: Candidates, rng: np.random.Generator,
             near: np.ndarray | None = None) -> np.ndarray | None:
        """A free configuration (rounded to 1e-6 rad) from up to CONFIG_ATTEMPTS batches,
        each put on the windings of :func:`windings`."""
        for _ in range(CONFIG_ATTEMPTS):
            batch = windings(np.asarray(sampler(rng), dtype=float).reshape(-1, 6), near)
            batch = np.round(batch, 6) + 0.0
            for i in rng.permutation(len(batch)):
                if self.free(batch[i]):
                    return batch[i]
        return None


def generate_problem(family: str, name: str, robot: Robot,
                     rng: np.random.Generator) -> Problem:
    """One random problem of ``family`` (see :data:`FAMILIES`), drawn from ``rng`` alone.

    Raises:
        UrrrtError: an unknown family, or no problem with the guarantees was found within
            the attempt limits (the message names the family).
    """
    if family not in BUILDERS:
        raise UrrrtError(f"unknown problem family {family!r}; valid: {', '.join(FAMILIES)}")
    for _ in range(SCENE_ATTEMPTS):
        layout = BUILDERS[family](robot, rng)
        try:
            judge = _Judge(robot, layout.obstacles)
        except SceneError as exc:  # an obstacle touches the fixed base: draw another cell
            log.debug("%s: cell redrawn: %s", name, exc)
            continue
        for _pair in range(PAIR_ATTEMPTS):
            start = judge.draw(layout.start, rng)
            if start is None:
                break
            goal = judge.draw(layout.goal, rng, start)
            if goal is None:
                break
            if judge.segment_collides(start, goal):
                return Problem(name, family, ROBOT, layout.obstacles, start, goal,
                               Path(f"{name}.json"))
    raise UrrrtError(f"no {family} problem with a free start and goal and a colliding straight "
                     f"segment was found in {SCENE_ATTEMPTS} scenes ({name})")


def problem_json(problem: Problem) -> str:
    """The bench problem JSON text of ``problem`` (bench/README.md; 1-space indent)."""
    data = {
        "name": problem.name, "family": problem.family, "robot": problem.robot, "frame": FRAME,
        "obstacles": [{"name": b.name, "type": "box", "center": list(b.center),
                       "size": list(b.size), "rpy": list(b.rpy)} for b in problem.obstacles],
        "start": [round(float(x), 6) for x in problem.start],
        "goal": [round(float(x), 6) for x in problem.goal],
    }
    return json.dumps(data, indent=1) + "\n"


def problem_name(family: str, seed: int, index: int) -> tuple[str, str]:
    """(family, name) of problem ``index`` of a run: ``<family>-<seed>-<index:06d>``;
    "mixed" takes the families in turn."""
    fam = FAMILIES[index % len(FAMILIES)] if family == "mixed" else family
    return fam, f"{fam}-{seed}-{index:06d}"


def problem_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of problem ``index`` of a run: the index-th child of
    ``SeedSequence(seed)`` (as ``SeedSequence(seed).spawn(n)[index]``, for any n > index)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def generate(family: str, count: int, seed: int, out_dir: str | Path,
             robot: Robot | None = None) -> Iterator[Path]:
    """Make ``count`` problems of ``family`` (or "mixed") and write one JSON file each.

    Problem i is drawn from :func:`problem_rng` ``(seed, i)`` alone; each file
    ``out_dir/<name>.json`` is written atomically as soon as it is made (a generator:
    iterate to run it, e.g. ``list(generate(...))``).

    Args:
        family: one of :data:`FAMILIES`, or "mixed".
        count: number of problems (>= 1).
        seed: the run's seed (>= 0).
        out_dir: output folder (created).
        robot: the UR5 (loaded when None).

    Yields:
        the path of each file written, in index order.

    Raises:
        UrrrtError: a bad family, count or seed, or a problem that could not be made.
    """
    if family != "mixed" and family not in FAMILIES:
        raise UrrrtError(f"unknown problem family {family!r}; valid: "
                         f"{', '.join(FAMILIES)}, mixed")
    if count < 1 or seed < 0:
        raise UrrrtError(f"count must be >= 1 and seed >= 0, got count={count}, seed={seed}")
    robot = robot or Robot.load(ROBOT)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for index in range(count):
        fam, name = problem_name(family, seed, index)
        problem = generate_problem(fam, name, robot, problem_rng(seed, index))
        yield atomic_write_text(out_dir / f"{name}.json", problem_json(problem))
