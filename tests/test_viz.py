"""The recorded meshcat scene (red obstacles, UR meshes, an animation that follows FK),
and the live server: it listens on loopback only and never outlives its parent."""

from __future__ import annotations

import base64
import contextlib
import ipaddress
import os
import re
import signal
import socket
import subprocess
import sys
import urllib.request
from urllib.parse import urlsplit

import numpy as np
import psutil
import pytest
import umsgpack

from urrrt.collision.scene import Scene
from urrrt.collision.shapes import Box, Cylinder, Sphere
from urrrt.kinematics.robot import Robot
from urrrt.timing.retime import retime
from urrrt.viz.viewer import (
    ANIMATION_FPS,
    OBSTACLE_COLOR,
    RecordingWindow,
    build_scene,
    meshcat_module,
    open_viewer,
    write_replay_html,
)

Q_A = np.radians([0, -90, 90, -90, -90, 0])
Q_B = np.radians([60, -80, 70, -80, -90, 30])


@pytest.fixture(scope="module")
def case():
    robot = Robot.load("ur5")
    scene = Scene(robot, (Box("crate", (-0.5, -0.3, 0.15), (0.2, 0.2, 0.3)),
                          Sphere("ball", (-0.4, 0.4, 0.4), 0.08),
                          Cylinder("post", (0.0, -0.6, 0.3), 0.05, 0.6)), padding=0.0)
    traj = retime(robot, np.array([Q_A, Q_B]), scene)
    return robot, scene, traj


def commands(html: str) -> list[dict]:
    blobs = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_replay_html_is_standalone_with_red_translucent_obstacles(case, tmp_path):
    robot, scene, traj = case
    out = write_replay_html(scene, traj, traj.path, tmp_path / "replay.html")
    html = out.read_text()
    assert "MeshCat.Viewer" in html and "http://" not in html.split("<script>")[0]
    cmds = commands(html)
    objects = {c["path"]: c for c in cmds if c["type"] == "set_object"}
    for name in scene.obstacle_names:
        obj = objects[f"/meshcat/obstacles/{name}"]["object"]
        material = obj["materials"][0]
        assert material["color"] == OBSTACLE_COLOR and material["transparent"]
        assert 0 < material["opacity"] < 1
    meshes = [p for p in objects if p.startswith(f"/meshcat/{robot.name}/visuals/")]
    assert len(meshes) == len(robot.visual_model.geometryObjects)
    assert "/meshcat/tool_path" in objects


def test_animation_is_real_time_and_follows_forward_kinematics(case):
    robot, scene, traj = case
    window = RecordingWindow()
    build_scene(meshcat_module().Visualizer(window=window), scene, traj, traj.path)
    anim = [c for c in commands(window.get_scene()) if c["type"] == "set_animation"][0]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    wrist = [p for p in clips if p.endswith("/visuals/wrist_3_link_0")][0]
    clip = clips[wrist]
    assert clip["fps"] == ANIMATION_FPS
    position = [t for t in clip["tracks"] if t["name"] == ".position"][0]["keys"]
    # Real time: the last key frame is at the trajectory's duration.
    assert position[-1]["time"] / ANIMATION_FPS == pytest.approx(traj.duration_s, abs=1.5 /
                                                                 ANIMATION_FPS)
    # Every key frame places wrist_3 where pinocchio FK puts it at that time.
    gid = robot.visual_model.getGeometryId("wrist_3_link_0")
    placement = robot.visual_model.geometryObjects[gid].placement.homogeneous
    for key in position[:: max(1, len(position) // 10)]:
        t = key["time"] / ANIMATION_FPS
        k = min(int(round(t * traj.rate_hz)), len(traj.q) - 1)
        expected = (robot.fk(traj.q[k], "wrist_3_link") @ placement)[:3, 3]
        assert np.allclose(key["value"], expected, atol=1e-9)


def test_optional_frame_axes(case):
    _, scene, traj = case
    window = RecordingWindow()
    build_scene(meshcat_module().Visualizer(window=window), scene, traj, traj.path, frames=True)
    paths = {c["path"] for c in commands(window.get_scene()) if c["type"] == "set_object"}
    assert {"/meshcat/frames/tool0", "/meshcat/frames/forearm_link"} <= paths


# ------------------------------------------------------------------ the live server
def process_tree(pid: int) -> list[psutil.Process]:
    """The process pid and all its descendants."""
    root = psutil.Process(pid)
    return [root, *root.children(recursive=True)]


def listening(procs: list[psutil.Process]) -> list[tuple[int, str, int]]:
    """(pid, ip, port) of every TCP socket the processes listen on (kernel tables via psutil)."""
    return [(p.pid, c.laddr.ip, c.laddr.port) for p in procs
            for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN]


def refused(host: str, port: int) -> bool:
    """True if a TCP connection to host:port is refused (nothing listens there)."""
    try:
        with socket.create_connection((host, port), timeout=3):
            return False
    except ConnectionRefusedError:
        return True


def outside_addresses() -> list[str]:
    """This machine's addresses other peers can reach: not loopback, not link-local."""
    out = []
    for addrs in psutil.net_if_addrs().values():
        for a in addrs:
            if a.family in (socket.AF_INET, socket.AF_INET6):
                ip = ipaddress.ip_address(a.address.split("%")[0])
                if not (ip.is_loopback or ip.is_link_local):
                    out.append(str(ip))
    return out


def assert_loopback_only(procs: list[psutil.Process], url: str) -> int:
    """The processes listen on loopback only and serve url's port; that port."""
    socks = listening(procs)
    assert socks, "the viewer listens nowhere"
    outside = [s for s in socks if not ipaddress.ip_address(s[1]).is_loopback]
    assert not outside, f"listening beyond loopback: {outside}"
    parts = urlsplit(url)
    assert parts.hostname == "127.0.0.1" and parts.port in {s[2] for s in socks}, (url, socks)
    for host in outside_addresses():
        assert refused(host, parts.port), f"{host}:{parts.port} accepts connections"
    return parts.port


def test_live_server_listens_on_loopback_only_and_holds_the_scene(case):
    _, scene, traj = case
    vis = open_viewer(scene, traj, traj.path)
    server = vis.window.server_proc
    try:
        port = assert_loopback_only([psutil.Process(server.pid)], vis.url())
        with urllib.request.urlopen(vis.url(), timeout=5) as page:
            assert page.status == 200 and b"MeshCat.Viewer" in page.read()
        # The scene the browser gets is the server's scene tree: ask the server for it.
        objects = {c["path"]: c for c in commands(vis.static_html()) if c["type"] == "set_object"}
        for name in scene.obstacle_names:
            material = objects[f"/meshcat/obstacles/{name}"]["object"]["materials"][0]
            assert material["color"] == OBSTACLE_COLOR
    finally:
        vis.close()
    assert server.returncode == 0  # it stopped by its own handler, not by SIGKILL
    assert refused("127.0.0.1", port)


@contextlib.contextmanager
def inherited_by_default(signum):
    """``signum`` at its default in this process while a child is started.  A signal the
    test runner inherited as ignored (``nohup`` ignores SIGHUP) is inherited by every child
    it starts, and the server rightly keeps it ignored; these tests are about the handler,
    so their children start with the default disposition, which they would have without
    nohup."""
    old = signal.signal(signum, signal.SIG_DFL)
    try:
        yield
    finally:
        signal.signal(signum, old)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP],
                         ids=lambda s: s.name)
def test_the_server_stops_cleanly_on_a_signal(signum):
    from urrrt.viz.window import start_server

    with inherited_by_default(signum):
        proc, _, web_url = start_server()
    try:
        os.kill(proc.pid, signum)
        assert proc.wait(timeout=5) == 0  # its handler ran (a default death is -signum)
        assert refused("127.0.0.1", urlsplit(web_url).port)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_the_server_stops_when_its_parent_is_killed():
    code = ("import time; from urrrt.viz.window import start_server; "
            "proc, _, url = start_server(); print(proc.pid, url, flush=True); time.sleep(60)")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pid, url = parent.stdout.readline().split()
    server = psutil.Process(int(pid))
    try:
        assert server.ppid() == parent.pid
        parent.kill()  # SIGKILL: the parent runs no cleanup at all
        parent.wait()
        server.wait(timeout=5)  # psutil.TimeoutExpired if it outlives its parent
        assert refused("127.0.0.1", urlsplit(url).port)
    finally:
        if server.is_running():
            server.kill()
        parent.stdout.close()


def test_an_ignored_sighup_stays_ignored():
    """`nohup urrrt show DIR`: the server inherits the ignored SIGHUP and keeps serving."""
    from urrrt.viz.window import start_server

    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        proc, _, web_url = start_server()
    finally:
        signal.signal(signal.SIGHUP, previous)
    try:
        os.kill(proc.pid, signal.SIGHUP)
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=1.0)
        assert not refused("127.0.0.1", urlsplit(web_url).port)
    finally:
        proc.terminate()
        assert proc.wait(timeout=5) == 0
