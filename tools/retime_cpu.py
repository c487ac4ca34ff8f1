#!/usr/bin/env python3
"""CPU time of retiming and its parts on the paths of a ``urrrt bench`` run.

    urrrt bench bench/ur5 --seeds 1 --baseline none --retime --out /tmp/t
    python tools/retime_cpu.py /tmp/t bench/ur5

Retimes every path in ``OUT/paths/`` (default settings, the bench's 0.01 m padding) and
reports, per path, the median and 90th percentile of the thread CPU time of
:func:`urrrt.timing.retime.retime` (which a busy machine inflates less than wall time;
each scene's checkers are built and toppra imported before timing) and of its three
parts: the blended curve with its certified check, the TOPP-RA solves, and the
verification of the trajectory; and the median trajectory duration.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import urrrt.timing.retime as rt
from urrrt.collision.scene import Scene
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot

PARTS = ("_blended_pieces", "solve_toppra", "verify_trajectory")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the output folder of a urrrt bench run")
    parser.add_argument("problems", type=Path, help="its problem folder")
    args = parser.parse_args()
    robot = Robot.load("ur5")
    cases = []
    for file in sorted((args.out / "paths").glob("*.json")):
        name = file.stem.rsplit("-", 1)[0]
        problem = load_problem(args.problems / f"{name}.json")
        scene = Scene(robot, problem.obstacles, 0.01, allowed=problem.allowed)
        scene.checker  # noqa: B018 - built before timing
        cases.append((scene, np.array(json.loads(file.read_text())["path"])))
    rt.retime(robot, cases[0][1], cases[0][0])  # toppra's import
    spent: dict[str, float] = {}

    def timed(name: str):
        inner = getattr(rt, name)

        def call(*a, **kw):
            t0 = time.thread_time()
            try:
                return inner(*a, **kw)
            finally:
                spent[name] = spent.get(name, 0.0) + time.thread_time() - t0
        return call

    for name in PARTS:
        setattr(rt, name, timed(name))
    total, parts, duration = [], {name: [] for name in PARTS}, []
    for scene, path in cases:
        spent.clear()
        t0 = time.thread_time()
        traj = rt.retime(robot, path, scene)
        total.append(time.thread_time() - t0)
        duration.append(traj.duration_s)
        for name in PARTS:
            parts[name].append(spent.get(name, 0.0))
    print(f"{len(cases)} paths, CPU ms per path: retime (verify included) median "
          f"{1e3 * np.median(total):.2f}, p90 {1e3 * np.percentile(total, 90):.2f}; "
          + "; ".join(f"{name} median {1e3 * np.median(v):.2f}" for name, v in parts.items())
          + f"; trajectory duration median {np.median(duration):.3f} s, "
          f"sum {np.sum(duration):.3f} s")


if __name__ == "__main__":
    main()
