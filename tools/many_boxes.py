"""Write a TOML config of a table problem with n extra small boxes on its table top.

The boxes are those of ``urrrt bench --scaling`` (:func:`urrrt.bench.scaling.table_boxes`:
2 to 5 cm, seeded, clear of the arm at the start and the goal), so the config plans the
same start and goal as the bench.  Lengths m, angles rad.

    python tools/many_boxes.py bench/ur5/table-000.json 10000 /tmp/cell10k.toml
    urrrt plan /tmp/cell10k.toml --out /tmp/cell10k
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from urrrt.bench.scaling import table_boxes
from urrrt.collision.scene import DEFAULT_PADDING
from urrrt.io.problems import load_problem
from urrrt.kinematics.robot import Robot


def _numbers(values) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def config_text(problem_path: Path, n: int, seed: int = 0) -> str:
    """The TOML text: the problem's start, goal (joints) and obstacles, then ``n`` boxes."""
    problem = load_problem(problem_path)
    robot = Robot.load(problem.robot)
    boxes = table_boxes(problem, robot, n, DEFAULT_PADDING, np.random.default_rng([seed, 0]))
    lines = [
        f'title = "{problem.name} with {n} small boxes on the table"',
        f"padding = {DEFAULT_PADDING}",
        "floor = false",
        "",
        "[robot]",
        f'name = "{problem.robot}"',
        "",
        "[start]",
        f"joints = {_numbers(problem.start)}",
        "",
        "[goal]",
        f"joints = {_numbers(problem.goal)}",
        "",
        "[planner]",
        "seed = 0",
    ]
    for box in tuple(problem.obstacles) + boxes:
        lines += ["", "[[obstacles]]", 'type = "box"', f'name = "{box.name}"',
                  f"center = {_numbers(box.center)}", f"size = {_numbers(box.size)}",
                  f"rpy = {_numbers(box.rpy)}"]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("problem", type=Path, help="a table problem JSON (bench/ur5/table-*.json)")
    parser.add_argument("n", type=int, help="boxes to add")
    parser.add_argument("out", type=Path, help="the TOML file to write")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    args.out.write_text(config_text(args.problem, args.n, args.seed))


if __name__ == "__main__":
    main()
