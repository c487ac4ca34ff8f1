"""The compiled shortcut (urrrt.collision.kernels.shortcut) against the Python reference.

Truth: :mod:`independent` (coal on the URDF meshes, unpadded, checked densely) for every
edge of the result; the Python :func:`prune` / :func:`random_shortcut` for the path.
The two make the same decisions on the same verdicts of the same (deterministic)
checker, and the reference sums the norms in the kernel's order, so the assertion is
equality, bit for bit, not a tolerance.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from independent import build_truth, dense_free

from urrrt.collision.scene import Scene
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot
from urrrt.planning.plan import plan
from urrrt.planning.shortcut import ShortcutSettings, shortcut
from urrrt.transforms import path_length

BENCH = Path(__file__).resolve().parents[1] / "bench" / "ur5"


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("ur5")


def planned(robot, name, padding):
    problem = load_problem(BENCH / f"{name}.json")
    scene = Scene(robot, problem.obstacles, padding)
    res = plan(scene, problem.start, problem.goal, rng=0)
    assert res.success, res.reason
    return problem, scene, res.path


def coal_finishes(scene, monkeypatch) -> list[int]:
    """Counts the segments the checker finishes with coal (the kernel's SHORTCUT_PENDING)."""
    calls: list[int] = []
    finish = scene.checker.finish_motion

    def counted(q_a, q_b, st):
        calls.append(1)
        return finish(q_a, q_b, st)

    monkeypatch.setattr(scene.checker, "finish_motion", counted)
    return calls


# clutter-007 and wall-000 make the kernel hand segments to coal (checked below)
@pytest.mark.parametrize("name, padding", [("clutter-007", 0.0), ("wall-000", 0.01)])
def test_compiled_shortcut_equals_the_reference_and_stays_free(robot, name, padding,
                                                               monkeypatch):
    problem, scene, path = planned(robot, name, padding)
    finished = coal_finishes(scene, monkeypatch)
    out = shortcut(scene, path, rng=3)
    assert finished, "no segment went to coal: the PENDING boundary is not exercised"
    ref = shortcut(scene, path, rng=3, settings=ShortcutSettings(compiled=False))
    np.testing.assert_array_equal(out.path, ref.path)
    assert out.segments_checked == ref.segments_checked
    np.testing.assert_array_equal(out.path[0], problem.start)
    np.testing.assert_array_equal(out.path[-1], problem.goal)
    assert out.length_after == pytest.approx(path_length(out.path))
    assert out.length_after <= path_length(path) + 1e-12
    truth = build_truth(robot, problem.obstacles, padding)
    assert all(dense_free(truth, a, b, 0.005) for a, b in zip(out.path[:-1], out.path[1:],
                                                              strict=True))
    again = shortcut(scene, path, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(out.path, again.path)


def test_compiled_shortcut_without_pruning_or_attempts(robot):
    """prune off: only the random attempts; no attempts: only the pruning; each equal to
    the reference, and never longer than the input."""
    _, scene, path = planned(robot, "shelf-001", 0.01)
    for s in (ShortcutSettings(prune=False, iterations=30), ShortcutSettings(iterations=0)):
        out = shortcut(scene, path, rng=1, settings=s)
        ref = shortcut(scene, path, rng=1, settings=dataclasses.replace(s, compiled=False))
        np.testing.assert_array_equal(out.path, ref.path)
        assert out.length_after <= out.length_before + 1e-12
        assert all(scene.check_motion(a, b) for a, b in zip(out.path[:-1], out.path[1:],
                                                            strict=True))


def test_compiled_shortcut_keeps_the_input_when_the_time_limit_is_spent(robot):
    """A limit that has passed before the first check stops the kernel before any work:
    the input path comes back as it was."""
    _, scene, path = planned(robot, "window-002", 0.01)
    out = shortcut(scene, path, rng=0, settings=ShortcutSettings(time_limit_s=1e-9))
    np.testing.assert_array_equal(out.path, path)
    assert out.segments_checked == 0
