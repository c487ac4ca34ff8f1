"""``urrrt show``: a viewer that only this machine sees, stopped with its server by a signal."""

from __future__ import annotations

import re
import select
import signal
import subprocess
import sys
import time
from urllib.parse import urlsplit

import psutil
import pytest
from test_viz import assert_loopback_only, inherited_by_default, process_tree, refused

from urrrt.pipeline import run

CONFIG = """
title = "one box between two joint poses"
[robot]
name = "ur5"
[start]
joints_deg = [0, -90, 90, -90, -90, 0]
[goal]
joints_deg = [40, -80, 80, -90, -90, 0]
[[obstacles]]
type = "box"
name = "crate"
center = [0.35, 0.35, 0.15]
size = [0.25, 0.25, 0.3]
[output]
urscript = false
plots = false
replay = false
"""


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """An output folder of a successful pipeline run."""
    folder = tmp_path_factory.mktemp("show")
    (folder / "cell.toml").write_text(CONFIG, encoding="utf-8")
    outcome = run(folder / "cell.toml", folder / "out", progress=False)
    assert outcome.success, outcome
    return folder / "out"


def start_show(out_dir, timeout_s: float = 60.0) -> tuple[subprocess.Popen, str]:
    """`urrrt show out_dir` in a subprocess and the viewer URL it prints on stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "urrrt.cli.main", "show", str(out_dir)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], deadline - time.monotonic())
        line = proc.stderr.readline() if ready else ""
        if not line:
            break
        seen.append(line)
        match = re.search(r"(http://\S+)", line)
        if match:
            return proc, match.group(1)
    proc.kill()
    raise AssertionError(f"urrrt show printed no URL: {''.join(seen)!r}")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP],
                         ids=lambda s: s.name)
def test_show_serves_loopback_only_and_a_signal_stops_everything(result, signum):
    with inherited_by_default(signum):
        proc, url = start_show(result)
    tree = process_tree(proc.pid)
    try:
        assert len(tree) >= 2, "no server process"  # urrrt and its meshcat server
        port = assert_loopback_only(tree, url)
        proc.send_signal(signum)
        gone, alive = psutil.wait_procs(tree, timeout=5)
        assert not alive, f"still running after {signum.name}: {alive}"
        assert proc.wait() == 0  # the viewer's normal end
        assert refused("127.0.0.1", port), f"something still listens on {port}"
        assert urlsplit(url).path == "/static/"
    finally:
        for p in tree:
            if p.is_running():
                p.kill()
        proc.stderr.close()
