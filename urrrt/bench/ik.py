"""IK throughput: urrrt's ik_batch against ``ur_analytic_ik`` (``urrrt bench --ik N``).

Both solve the same N seeded random reachable poses (FK of random configurations inside
the joint limits).  Timings are per pose, the median over several repeats, the two
solvers timed alternately in one process so that both see the same machine load.

The match is taken on two models of the arm:

* **published DH** -- a URDF written from Universal Robots' published DH table
  (:func:`dh_urdf`), the model ``ur_analytic_ik`` implements.  Both solve the same
  kinematics, so every solution of one must be a solution of the other within
  ``MATCH_TOL`` rad (modulo 2 pi) and the counts per pose must agree, on every pose.
* **stock URDF** -- the arm as urrrt loads it.  Its joint frames differ from the
  published table by ~5e-12 rad (example-robot-data) or ~3e-10 rad (Universal Robots'
  e-Series files); ``ur_analytic_ik`` then solves a slightly different arm, and near a
  wrist or elbow singularity the difference is amplified in joint space.  The figures are
  reported as they are.

Frames: ``ur_analytic_ik`` takes the pose of tool0 in the UR controller ``base`` (DH frame
0, ``base_link`` turned by pi about z) and returns DH joint angles; both are converted
with :func:`urrrt.kinematics.ik.ur_geometry`.

Near-singular poses are solved like any other.  At ``|sin theta5| < 1e-9`` urrrt merges
the two wrist branches with joint 6 at ``q_ref[5] = 0`` and ur_analytic_ik puts theta6 =
atan2(0, 0) = 0 as well; random configurations come that close with probability ~1e-9,
so the section counts the poses within 1e-3 of a wrist or elbow singularity instead.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from urrrt.errors import InvalidArgument
from urrrt.kinematics.dh import published_table
from urrrt.kinematics.ik import ik_batch, ur_geometry
from urrrt.kinematics.robot import Robot
from urrrt.transforms import rigid_inverse, wrap_angle

#: Joint-space agreement (rad, modulo 2 pi) of a solution with its partner in the other solver.
MATCH_TOL = 1e-9
#: |sin| of the wrist (theta5) or elbow (theta3) angle below which a pose counts as near-singular.
NEAR_SINGULAR = 1e-3
#: Default number of timing repeats (the median is reported).
REPEATS = 5
REFERENCE = "ur_analytic_ik"


@dataclass(frozen=True)
class Match:
    """How the solutions of the two solvers pair up on N poses.

    Attributes:
        model: "published DH" or "stock URDF".
        poses: N.
        count_agree: poses where both give the same number of solutions.
        matched: poses where every solution of each has a partner in the other within
            ``MATCH_TOL`` rad (modulo 2 pi) and the counts agree.
        max_diff_rad: largest distance (rad, max over joints, modulo 2 pi) of a solution
            from its nearest partner, over all poses.
        solutions: total number of urrrt solutions.
    """

    model: str
    poses: int
    count_agree: int
    matched: int
    max_diff_rad: float
    solutions: int


@dataclass(frozen=True)
class IKComparison:
    """Result of :func:`compare_ik`.

    Attributes:
        robot: the arm's name.
        poses: number of poses N.
        seed: seed of the random configurations.
        repeats: timing repeats.
        batch_us: median per-pose time of ``ik_batch`` over the N poses (input checks
            included), microseconds.
        reference: "ur_analytic_ik <version>", or None when it is not installed.
        reference_us: median per-pose time of its ``inverse_kinematics`` (one call per
            pose), microseconds; NaN without it.
        speedup: reference_us / batch_us (> 1: ik_batch is faster); NaN without it.
        near_singular: poses within ``NEAR_SINGULAR`` of a wrist or elbow singularity.
        matches: one :class:`Match` per model (empty without the reference).
        note: why the reference is missing, else "".
    """

    robot: str
    poses: int
    seed: int
    repeats: int
    batch_us: float
    reference: str | None
    reference_us: float
    speedup: float
    near_singular: int
    matches: tuple[Match, ...]
    note: str = ""

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return asdict(self)


def dh_urdf(name: str) -> str:
    """A URDF of the arm ``name`` written from its published standard-DH table.

    Links carry no geometry; ``base_link`` is the root, DH frame 0 is ``base_link``
    turned by pi about z (the UR controller ``base``), joint i turns about z of the link
    frame ``Rz(theta_i)`` after DH frame i-1, and ``tool0`` is DH frame 6.  Limits
    +-2 pi (+-pi for the elbow, as the stock arms).

    Raises:
        DHTableError: no published table for ``name``.
    """
    table = published_table(name)
    joints = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    links = ["base_link", "base"] + [f"{j}_link" for j in joints] + ["tool0"]
    parts = [f'<robot name="{table.name}_published_dh">']
    parts += [f'  <link name="{link}"/>' for link in links]

    def joint(name: str, kind: str, parent: str, child: str, xyz, rpy, extra: str = "") -> str:
        xyz_s = " ".join(repr(float(v)) for v in xyz)
        rpy_s = " ".join(repr(float(v)) for v in rpy)
        return (f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/>'
                f'<child link="{child}"/><origin xyz="{xyz_s}" rpy="{rpy_s}"/>{extra}</joint>')

    parts.append(joint("base_link-base", "fixed", "base_link", "base", (0, 0, 0), (0, 0, math.pi)))
    prev, xyz, rpy = "base", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    for i, name_i in enumerate(joints):
        limit = math.pi if name_i == "elbow" else 2 * math.pi
        extra = (f'<axis xyz="0 0 1"/><limit lower="{-limit!r}" upper="{limit!r}" '
                 'effort="100" velocity="3.14"/>')
        parts.append(joint(f"{name_i}_joint", "revolute", prev, f"{name_i}_link", xyz, rpy, extra))
        prev = f"{name_i}_link"
        xyz = (table.a[i], 0.0, table.d[i])  # Tz(d_i) Tx(a_i) Rx(alpha_i) to the next joint
        rpy = (table.alpha[i], 0.0, 0.0)
    parts.append(joint("flange-tool0", "fixed", prev, "tool0", xyz, rpy))
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def random_poses(robot: Robot, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n configurations uniform in the joint limits ((n, 6) rad) and their tool0 poses
    ((n, 4, 4) in the root frame, m)."""
    Q = rng.uniform(robot.q_lower, robot.q_upper, size=(n, 6))
    return Q, np.array([robot.fk(q) for q in Q])


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence file descriptor 1: the reference's C++ code may print a warning per pose."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _reference(name: str) -> tuple[Callable | None, str | None, str]:
    """(ur_analytic_ik's inverse_kinematics of the arm, its label, why missing)."""
    try:
        import ur_analytic_ik
    except ImportError:
        return None, None, (f"{REFERENCE} is not installed: pip install ur-analytic-ik "
                            "(it is in urrrt's `bench` and `test` extras)")
    module = getattr(ur_analytic_ik, name, None)
    if module is None:
        return None, None, f"{REFERENCE} has no model {name!r}"
    version = importlib.metadata.version("ur-analytic-ik")
    return module.inverse_kinematics, f"{REFERENCE} {version}", ""


def _reference_solutions(solve: Callable, robot: Robot, T: np.ndarray) -> list[np.ndarray]:
    """The reference's solutions of (N, 4, 4) root-frame poses, as URDF angles (k, 6) rad."""
    g = ur_geometry(robot)
    poses = [np.ascontiguousarray(t) for t in _in_dh0(robot, T)]
    with _quiet_stdout():
        raw = [solve(t) for t in poses]
    return [g.q_of_theta(np.array(s).reshape(-1, 6)) for s in raw]


def match(model: str, robot: Robot, T: np.ndarray, reference: list[np.ndarray]) -> Match:
    """Pair ik_batch's solutions of T (N, 4, 4) with the reference's (N lists of (k, 6) rad)."""
    batch = ik_batch(robot, T)
    agree = matched = total = 0
    worst = 0.0
    for i, theirs in enumerate(reference):
        ours = batch.solutions(i)
        total += len(ours)
        same_count = len(ours) == len(theirs)
        agree += same_count
        if not len(ours) or not len(theirs):
            matched += same_count
            continue
        d = np.max(np.abs(wrap_angle(ours[:, None, :] - theirs[None, :, :])), axis=2)
        far = max(float(d.min(axis=1).max()), float(d.min(axis=0).max()))
        worst = max(worst, far)
        matched += same_count and far <= MATCH_TOL
    return Match(model, len(T), agree, matched, worst, total)


def _time_per_pose(fn: Callable[[], object], n: int) -> float:
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) / n * 1e6


def compare_ik(robot_name: str, n: int, *, seed: int = 0, repeats: int = REPEATS,
               work_dir: str | Path) -> IKComparison:
    """Time ik_batch and ur_analytic_ik on n seeded random poses of a built-in arm; match them.

    Args:
        robot_name: a built-in arm that has a published DH table (ur3 ... ur30).
        n: number of poses.
        seed: seed of the random configurations.
        repeats: timing repeats (median reported).
        work_dir: folder for the published-DH URDF (written as ``<name>_published_dh.urdf``).

    Raises:
        InvalidArgument: n or repeats < 1.
        DHTableError / RobotLoadError: unknown arm.
    """
    if n < 1 or repeats < 1:
        raise InvalidArgument(f"the IK comparison needs n >= 1 poses and repeats >= 1, got "
                              f"n = {n}, repeats = {repeats}")
    rng = np.random.default_rng(seed)
    robot = Robot.load(robot_name)
    Q, T = random_poses(robot, n, rng)
    near = int(np.sum((np.abs(np.sin(Q[:, 4])) < NEAR_SINGULAR)
                      | (np.abs(np.sin(Q[:, 2])) < NEAR_SINGULAR)))
    ik_batch(robot, T[:1])  # compile / load the kernel outside the timing
    solve, label, note = _reference(robot_name)
    poses = [np.ascontiguousarray(t) for t in _in_dh0(robot, T)]
    ours, theirs = [], []
    for _ in range(repeats):  # alternate, so both see the same load
        ours.append(_time_per_pose(lambda: ik_batch(robot, T), n))
        if solve is not None:
            with _quiet_stdout():
                theirs.append(_time_per_pose(lambda: [solve(t) for t in poses], n))
    batch_us = statistics.median(ours)
    if solve is None:
        return IKComparison(robot_name, n, seed, repeats, batch_us, None, math.nan, math.nan,
                            near, (), note)
    ref_us = statistics.median(theirs)
    matches = [match("stock URDF", robot, T, _reference_solutions(solve, robot, T))]
    path = Path(work_dir) / f"{robot_name}_published_dh.urdf"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dh_urdf(robot_name))
    dh_robot = Robot.load(path)
    _, T_dh = random_poses(dh_robot, n, np.random.default_rng(seed))
    matches.insert(0, match("published DH", dh_robot, T_dh,
                            _reference_solutions(solve, dh_robot, T_dh)))
    return IKComparison(robot_name, n, seed, repeats, batch_us, label, ref_us,
                        ref_us / batch_us, near, tuple(matches))


def _in_dh0(robot: Robot, T: np.ndarray) -> np.ndarray:
    """(N, 4, 4) root-frame tool0 poses -> DH frame 6 in DH frame 0 (the reference's frames)."""
    g = ur_geometry(robot)
    return (rigid_inverse(robot.T_root_base_link @ g.T_base_link_dh0) @ T
            @ rigid_inverse(g.T_dh6_tool0))


def format_ik(c: IKComparison) -> str:
    """The "IK throughput" section of summary.md (Markdown)."""
    lines = [
        "## IK throughput",
        "",
        f"{c.poses} random reachable poses of the {c.robot} (FK of configurations uniform in "
        f"the joint limits, seed {c.seed}); per-pose time, median of {c.repeats} repeats.",
        "",
        "| solver | us per pose |",
        "|---|---|",
        f"| urrrt ik_batch (all 8 branches, FK-checked) | {c.batch_us:.2f} |",
    ]
    if c.reference is None:
        lines += ["", f"No comparison: {c.note}."]
        return "\n".join(lines) + "\n"
    lines += [
        f"| {c.reference} (one call per pose) | {c.reference_us:.2f} |",
        "",
        f"ik_batch is {c.speedup:.2f}x the throughput of {c.reference}.",
        "",
        f"Match (every solution of one within {MATCH_TOL:g} rad mod 2 pi of one of the other, "
        f"same count); {c.near_singular} of the poses are within {NEAR_SINGULAR:g} of a wrist or "
        "elbow singularity:",
        "",
        "| model | poses matched | counts agree | max difference rad | urrrt solutions |",
        "|---|---|---|---|---|",
    ]
    for m in c.matches:
        lines.append(f"| {m.model} | {m.matched}/{m.poses} | {m.count_agree}/{m.poses} | "
                     f"{m.max_diff_rad:.3g} | {m.solutions} |")
    lines += ["", "The published-DH model is the one the reference implements; the stock URDF's "
              "joint frames differ from it by 5e-12 rad (example-robot-data) to 3e-10 rad "
              "(Universal Robots' e-Series files), which singular poses amplify."]
    return "\n".join(lines) + "\n"


def bench_ik(out_dir: str | Path, n: int, robot_name: str, *, alone: bool, seed: int = 0,
             repeats: int = REPEATS) -> str:
    """Run :func:`compare_ik` and put its section into ``out_dir/summary.md``.

    Args:
        out_dir: the bench output folder.  With ``alone`` it is written here (through
            :class:`urrrt.io.outdir.OutputDir`, holding only summary.md); otherwise it is a
            finished planning bench output and the section is appended to its summary.md.
        n, robot_name, seed, repeats: see :func:`compare_ik`.

    Returns:
        The section (Markdown).
    """
    from urrrt.bench.runner import OUTPUT_KIND, atomic_write
    from urrrt.io.outdir import OutputDir

    with tempfile.TemporaryDirectory(prefix="urrrt-ik-") as work:
        text = format_ik(compare_ik(robot_name, n, seed=seed, repeats=repeats, work_dir=work))
    if alone:
        with OutputDir(out_dir, OUTPUT_KIND) as out:
            atomic_write(out.path("summary.md"), f"# urrrt bench: IK only\n\n{text}")
            out.commit()
    else:
        summary = Path(out_dir) / "summary.md"
        atomic_write(summary, summary.read_text(encoding="utf-8") + "\n" + text)
    return text
