"""``urrrt bench PROBLEMS_DIR --out DIR``: run the planning benchmark (see docs/bench.md).

PROBLEMS_DIR is a folder of problem JSON files (or ``-`` with ``--ik N``: only the IK
throughput comparison, see docs/ik.md), or a MotionBenchMaker folder of MoveIt
``requestNNNN.yaml`` + ``sceneNNNN.yaml`` files (told apart by its request files), which
needs ``--robot URDF [--srdf SRDF]`` and is planned with MoveIt's padding, 0 m, unless
``--padding`` says otherwise.

Exit code: 0 when the run completed and every path urrrt returned passed the
independent dense check (problems it failed to solve do not change the code: they
show in the summary); 3 when some returned urrrt path is invalid; 1 on an error.
"""

from __future__ import annotations

import argparse
import sys

from urrrt.cli.args import int_in, like_setting
from urrrt.collision.scene import DEFAULT_PADDING
from urrrt.errors import InvalidArgument, RobotLoadError, printable, shown
from urrrt.io.config import Config
from urrrt.io.moveit_input import MOVEIT_PADDING
from urrrt.io.problems import MBM_PATTERN, pattern_problem
from urrrt.planning.plan import PlannerSettings
from urrrt.planning.shortcut import ShortcutSettings

#: Exit code when a returned urrrt path fails the dense re-check.
EXIT_INVALID_PATH = 3
#: Most seeds per problem one run takes (urrrt and baseline each).
MAX_SEEDS = 1000


def problems_glob(text: str) -> str:
    """An argparse ``type=``: a file-name glob that stays inside PROBLEMS_DIR."""
    problem = pattern_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(f"{shown(text)} {problem}")
    return text


def scaling_series(text: str) -> tuple[str, ...]:
    """An argparse ``type=``: a comma-separated list of series of ``--scaling``."""
    from urrrt.bench.scaling import SCALING_SERIES

    names = tuple(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    bad = [n for n in names if n not in SCALING_SERIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{shown(text)}: give some of "
                                         f"{', '.join(SCALING_SERIES)}, comma-separated")
    return names


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bench",
        help="benchmark the planner (and OMPL) on a folder of problem files",
        description="Plan every problem with several seeds, re-check every path densely on "
        "the unpadded meshes, and compare with OMPL RRTConnect on the same checker.",
    )
    p.add_argument("problems_dir", metavar="PROBLEMS_DIR",
                   help="folder of problem JSON files, or a MotionBenchMaker folder "
                   "(requestNNNN.yaml + sceneNNNN.yaml)")
    p.add_argument("--robot", default=None, metavar="URDF",
                   help="MotionBenchMaker folder only: the robot's URDF (or a built-in name)")
    p.add_argument("--srdf", default=None, metavar="SRDF",
                   help="MotionBenchMaker folder only: the robot's SRDF")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created, or replaced if it holds an earlier urrrt "
                   "bench result and nothing else)")
    p.add_argument("--planner", default="rrt_connect", choices=("rrt_connect", "rrt"),
                   help="urrrt planner (default rrt_connect)")
    p.add_argument("--seeds", type=int_in(1, MAX_SEEDS), default=3, metavar="N",
                   help=f"seeds 0..N-1 per problem, 1 <= N <= {MAX_SEEDS} (default 3)")
    p.add_argument("--time-limit", type=like_setting(PlannerSettings, "time_limit_s"),
                   default=10.0, metavar="S", help="time limit per run in s (default 10)")
    p.add_argument("--padding", type=like_setting(Config, "padding"), default=None,
                   metavar="M",
                   help=f"planning padding in m (default {DEFAULT_PADDING:g} as in a config; "
                   "0, MoveIt's, for a MotionBenchMaker folder)")
    p.add_argument("--baseline", default="ompl", choices=("ompl", "none"),
                   help="baseline planner run in the same session (default ompl)")
    p.add_argument("--baseline-seeds", type=int_in(0, MAX_SEEDS), default=None, metavar="N",
                   help="baseline seeds per problem (default: same as --seeds)")
    p.add_argument("--problems", type=problems_glob, default=None, metavar="GLOB",
                   help=f"file-name glob inside PROBLEMS_DIR (default *.json; {MBM_PATTERN} "
                   "in a MotionBenchMaker folder)")
    p.add_argument("--limit", type=int_in(1, 100_000), default=None, metavar="K",
                   help="only the first K matching problems")
    p.add_argument("--retime", action="store_true",
                   help="also retime urrrt's paths (TOPP-RA) and report the durations")
    p.add_argument("--shortcut-iterations", type=like_setting(ShortcutSettings, "iterations"),
                   default=None, metavar="N",
                   help="random shortcut attempts per path (default: the library default, 12)")
    p.add_argument("--scaling", action="store_true",
                   help="instead: plan the table problems (--problems, default table-*.json) "
                        "with 10, 100 and 1000 small boxes added and report the scene build "
                        "and plan times per count (urrrt.bench.scaling)")
    p.add_argument("--scaling-series", default="boxes,split", metavar="LIST",
                   type=scaling_series,
                   help="series of --scaling, comma-separated (default boxes,split): 'boxes' "
                        "adds 10/100/1000 boxes (the problem gets harder), 'split' cuts the "
                        "10 boxes into 10/100/1000 sub-boxes that tile them (the same free "
                        "space, more primitives)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--ik", type=int_in(1, 100_000), default=None, metavar="N",
                   help="also time ik_batch against ur_analytic_ik on N random poses (section "
                   "'IK throughput'); PROBLEMS_DIR '-' runs only this")
    p.add_argument("--ik-robot", default="ur5", metavar="NAME",
                   help="built-in arm of --ik, ur3 ... ur30 (default ur5)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from urrrt.bench.runner import BenchSettings, RobotCache, run_bench
    from urrrt.bench.summary import format_summary
    from urrrt.io.problems import is_mbm_folder, load_mbm_problems, load_problems

    if args.problems_dir == "-":
        if args.ik is None:
            raise InvalidArgument("PROBLEMS_DIR '-' plans nothing; it needs --ik N")
        from urrrt.bench.ik import bench_ik

        print(bench_ik(args.out, args.ik, args.ik_robot, alone=True), end="")
        return 0
    robots = RobotCache()
    if args.scaling:
        return _run_scaling(args, robots)
    if is_mbm_folder(args.problems_dir):
        if args.robot is None:
            raise InvalidArgument(f"{printable(args.problems_dir)} is a MotionBenchMaker folder "
                                  "(requestNNNN.yaml + sceneNNNN.yaml); give the robot its "
                                  "problems were made for: --robot URDF [--srdf SRDF]")
        try:
            robot, _ = robots.get(args.robot, args.srdf)
        except RobotLoadError as exc:
            given = f"--robot {args.robot}" + (f" --srdf {args.srdf}" if args.srdf else "")
            raise RobotLoadError(f"{printable(given)}: {exc}") from exc
        problems = load_mbm_problems(args.problems_dir, robot, args.robot, args.srdf,
                                     args.problems or MBM_PATTERN, args.limit)
    else:
        if args.robot is not None or args.srdf is not None:
            raise InvalidArgument("--robot and --srdf apply to a MotionBenchMaker folder; "
                                  f"the problem files in {printable(args.problems_dir)} name "
                                  "their robot themselves")
        problems = load_problems(args.problems_dir, args.problems or "*.json", args.limit)
    if args.padding is not None:
        padding = args.padding
    else:
        padding = MOVEIT_PADDING if is_mbm_folder(args.problems_dir) else DEFAULT_PADDING
    settings = BenchSettings(
        planner=args.planner, seeds=args.seeds, time_limit_s=args.time_limit,
        padding=padding, baseline=args.baseline, baseline_seeds=args.baseline_seeds,
        retime=args.retime, shortcut_iterations=args.shortcut_iterations,
    )
    n_base = 0 if args.baseline == "none" else (
        args.seeds if args.baseline_seeds is None else args.baseline_seeds
    )
    total = len(problems) * (args.seeds + n_base)
    bar = tqdm(total=total, file=sys.stderr, unit="run", disable=args.no_progress,
               mininterval=0.5)
    counts: dict[str, list[int]] = {}

    def progress(row: dict) -> None:
        ok = counts.setdefault(row["planner"], [0, 0])
        ok[0] += bool(row["success"] and row["valid"])
        ok[1] += 1
        bar.set_postfix_str(
            f"{row['problem']} " + " ".join(f"{k} {v[0]}/{v[1]}" for k, v in counts.items())
        )
        bar.update(1)

    try:
        report = run_bench(problems, args.out, settings, progress=progress, robots=robots)
    finally:
        bar.close()
    print(format_summary(report.summary), end="")
    if args.ik is not None:
        from urrrt.bench.ik import bench_ik

        print(bench_ik(args.out, args.ik, args.ik_robot, alone=False), end="")
    print(f"results: {args.out}/results.csv, {args.out}/summary.md, {args.out}/paths/")
    if report.summary["invalid_paths"]:
        print(f"urrrt bench: {len(report.summary['invalid_paths'])} returned path(s) are "
              "invalid (see summary.md)", file=sys.stderr)
        return EXIT_INVALID_PATH
    return 0


def _run_scaling(args: argparse.Namespace, robots) -> int:
    """``urrrt bench --scaling``: the table of :mod:`urrrt.bench.scaling` into ``summary.md``."""
    from urrrt.bench.runner import BenchSettings
    from urrrt.bench.scaling import format_scaling, run_scaling, write_scaling_csv
    from urrrt.io.outdir import OutputDir
    from urrrt.io.problems import load_problems

    problems = load_problems(args.problems_dir, args.problems or "table-*.json", args.limit)
    robot, _ = robots.get(problems[0].robot, None)
    padding = DEFAULT_PADDING if args.padding is None else args.padding
    settings = BenchSettings(planner=args.planner, seeds=args.seeds,
                             time_limit_s=args.time_limit, padding=padding, baseline="none",
                             shortcut_iterations=args.shortcut_iterations)
    report = run_scaling(problems, robot, settings, series=args.scaling_series)
    text = format_scaling(report.rows)
    with OutputDir(args.out, "bench-scaling") as out:
        out.path("summary.md").write_text(text)
        write_scaling_csv(out.path("results.csv"), report.runs)
        out.commit()
    print(text, end="")
    print(f"results: {args.out}/summary.md, {args.out}/results.csv")
    return 0
