"""Importing the CLI does not import the heavy optional modules (a property of sys.modules).

Each is imported where it is used: matplotlib by the plots, toppra by the time-optimal
retiming, meshcat by the viewer and replay, scipy.optimize by the reach check, scipy.spatial
when a motion checker is built.  The check runs in a fresh interpreter, so modules that
other tests imported do not count.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import urrrt
from urrrt.cli.main import YOUNG_GC_THRESHOLD

HEAVY = ("matplotlib", "toppra", "meshcat", "scipy.optimize", "scipy.spatial",
         "scipy.interpolate")


def _imported_after(statement: str) -> set[str]:
    """The modules a fresh interpreter holds after ``statement``, importing the urrrt that
    this test process imported (its folder first on the path, and the working directory)."""
    root = str(Path(urrrt.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, timeout=300, cwd=root, env=env).stdout
    return set(json.loads(out.splitlines()[-1]))


def _heavy(modules: set[str]) -> set[str]:
    return {m for m in modules for h in HEAVY if m == h or m.startswith(h + ".")}


def test_cli_main_imports_no_heavy_optional_module():
    assert _heavy(_imported_after("import urrrt.cli.main")) == set()


def test_cli_main_imports_no_dependency():
    """``urrrt.cli.main`` (the program's entry) imports none of urrrt's dependencies, so
    that main() sets the collector up before they are imported; the public names come on
    first use, all of them as before."""
    modules = _imported_after("import urrrt.cli.main")
    assert not {"numpy", "numba", "coal", "pinocchio", "tqdm"} & modules
    assert "numba" in _imported_after("import urrrt\nurrrt.Robot")
    assert {"urrrt.io.config", "urrrt.planning.task"} <= _imported_after("import urrrt\nurrrt.io")


def test_the_lazy_names_are_the_public_api():
    """Every name of ``urrrt.__all__`` is imported on first use from the module that
    defines it, and nothing else is."""
    lazy = [n for names in urrrt._PUBLIC.values() for n in names]
    assert sorted(lazy) == sorted(urrrt.__all__)
    for module, names in urrrt._PUBLIC.items():  # classes and functions say where they live
        assert all(getattr(urrrt, n).__module__ == module for n in names
                   if callable(getattr(urrrt, n)))


def test_the_check_sees_a_heavy_import():
    """The same check does see scipy.optimize once the reach module's function is called."""
    modules = _imported_after(
        "import urrrt.kinematics.reach as r\n"
        "from urrrt.kinematics.robot import Robot\n"
        "r.arm_reach(Robot.load('ur5e'))")
    assert "scipy.optimize" in _heavy(modules)


def test_loading_and_checking_an_in_reach_config_imports_no_heavy_module():
    """The legacy demo's poses lie within the stretched arm's distance: the reach check
    needs no scipy.optimize, and reading the config none of the heavy modules."""
    modules = _imported_after(
        "from urrrt.build import check_reach, load_robot\n"
        "from urrrt.pipeline import load_any\n"
        "cfg = load_any('configs/legacy_input.txt')\n"
        "check_reach(cfg, load_robot(cfg))")
    assert _heavy(modules) == set()


def test_only_the_program_freezes_the_collector():
    """main() run as the program (no argv) takes the objects alive out of the cyclic
    collector's view (gc.freeze) and collects its youngest generation less often;
    main(argv) called from Python leaves the collector alone."""
    root = str(Path(urrrt.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    code = ("import contextlib, gc, io, sys\n"
            "from urrrt.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    before = gc.get_threshold()\n"
            "    a = main([])\n"
            "    frozen_by_call, by_call = gc.get_freeze_count(), gc.get_threshold()\n"
            "    sys.argv = ['urrrt']\n"
            "    b = main()\n"
            "print(before == by_call, gc.get_threshold()[0], a, b, frozen_by_call,\n"
            "      gc.get_freeze_count())")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, timeout=300, cwd=root, env=env).stdout.split()
    same_threshold, young, a, b, frozen_by_call, frozen_by_program = out[-6:]
    a, b, frozen_by_call, frozen_by_program = map(int, (a, b, frozen_by_call, frozen_by_program))
    assert (a, b) == (2, 2)  # no command: the help, exit code 2, both ways
    assert frozen_by_call == 0 and same_threshold == "True"
    assert int(young) == YOUNG_GC_THRESHOLD
    assert frozen_by_program > 10_000  # the interpreter's, argparse's and urrrt's objects


def test_a_named_subcommand_imports_only_its_module():
    """The parser of ``urrrt plan ...`` imports no other subcommand's module (the bench
    families come with ``urrrt bench`` and ``generate``); the full parser does."""
    one = _imported_after("from urrrt.cli.main import build_parser\n"
                          "build_parser(['-v', 'plan', 'in.txt', '--out', 'o'])")
    full = _imported_after("from urrrt.cli.main import build_parser\nbuild_parser()")
    assert "urrrt.cli.plan" in one and "urrrt.cli.bench" not in one
    assert "urrrt.bench.families" not in one
    assert {"urrrt.cli.bench", "urrrt.bench.families"} <= full


def test_a_subcommand_parses_and_helps_as_in_the_full_parser():
    """Each subcommand's parser built alone gives the same help and parse as the parser
    with every subcommand."""
    from urrrt.cli.main import COMMANDS, build_parser

    def sub_help(parser, name):
        action = next(a for a in parser._actions if a.dest == "command")
        return action.choices[name].format_help()

    full = build_parser()
    for module in COMMANDS:
        name = module.replace("_", "-")
        alone = build_parser(["-v", name])
        assert sub_help(alone, name) == sub_help(full, name)
        assert len(next(a for a in alone._actions if a.dest == "command").choices) == 1
    argv = ["plan", "configs/legacy_input.txt", "--out", "o"]
    assert vars(build_parser(argv).parse_args(argv)) == vars(full.parse_args(argv))
