"""The live viewer's state without a browser: seeking, waypoints, the panel, picking a run."""

from __future__ import annotations

import shutil

import pytest
from replay_helpers import DATA, free_port

from reachbot.replay.scene import find_runs, load_scene
from reachbot.replay.viewer import PortBusy, Replay, check_port, panel_markdown


def test_panel_shows_efforts_against_limits(short_run):
    sc = load_scene(short_run)
    text = panel_markdown(sc, 0)
    assert "force N / 5" in text and "torque N m / 2.5" in text
    assert "least factor of safety" in text and "margin" in text
    assert text.count("| closed |") == 4


def test_seek_play_and_pick_a_run(short_run, tmp_path):
    folder = tmp_path / "runs"
    shutil.copytree(short_run, folder / "a")
    shutil.copytree(short_run, folder / "b")
    (folder / "b" / "scenario.toml").write_text(
        (folder / "b" / "scenario.toml").read_text().replace('name = "short"', 'name = "other"'))
    meta = (folder / "b" / "metrics.json").read_text().replace('"scenario": "short"',
                                                                '"scenario": "other"')
    (folder / "b" / "metrics.json").write_text(meta)
    runs = [(p.name, p) for p in find_runs(folder)]
    assert [r[0] for r in runs] == ["a", "b"]
    replay = Replay(load_scene(folder / "a"), port=free_port(), runs=runs, current="a").start()
    try:
        wp = replay.scene.waypoints[1]
        replay.g_wp.value = "2: boom 3 to anchor 4"  # jump to waypoint 2
        assert replay.scene.t[replay.frame] == pytest.approx(wp["start"], abs=0.03)
        assert replay.g_time.value == pytest.approx(replay.scene.t[replay.frame])
        replay.seek(10.0)
        assert abs(replay.scene.t[replay.frame] - 10.0) < 0.03
        with pytest.raises(PortBusy):
            check_port(replay.port)
        assert replay.switch("b") and replay.scene.name == "other" and replay.frame == 0
    finally:
        replay.stop()


def test_planned_scenario_view():
    replay = Replay(load_scene(DATA / "short.toml"), port=free_port()).start()
    try:
        assert replay.scene.kind == "plan"
        replay.seek(2)
        assert replay.frame == 2 and "stance 2" in replay.g_panel.content
    finally:
        replay.stop()


def _ask(port: int, host: str, origin: str | None = None, websocket: bool = False) -> int:
    """The HTTP status the viewer answers a request with these headers."""
    import socket

    lines = ["GET / HTTP/1.1", f"Host: {host}"]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    if websocket:
        lines += ["Upgrade: websocket", "Connection: Upgrade",
                  "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version: 13",
                  "Sec-WebSocket-Protocol: viser-v1.1.1"]
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = s.recv(256).decode("latin-1")
    return int(head.split()[1])


def test_only_loopback_host_and_origin_are_served(short_run):
    """A page elsewhere (any Origin but the viewer's own) cannot open the websocket, and a
    request addressed to another name (DNS rebinding) is refused, the page and the socket."""
    port = free_port()
    replay = Replay(load_scene(short_run), port=port).start()
    try:
        assert replay.filtered
        own = f"127.0.0.1:{port}"
        for host in (own, f"localhost:{port}", f"[::1]:{port}"):
            assert _ask(port, host) == 200, host
        for host in (f"evil.example:{port}", "127.0.0.1:1", "127.0.0.1", f"127.0.0.2:{port}",
                     f"localhost.evil.example:{port}"):
            assert _ask(port, host) == 403, host
        assert _ask(port, own, f"http://{own}", websocket=True) == 101
        assert _ask(port, own, f"http://localhost:{port}", websocket=True) == 101
        for origin in ("http://evil.example", f"https://{own}", f"http://{own}.evil.example",
                       "null", f"http://127.0.0.1:{port + 1}"):
            assert _ask(port, own, origin, websocket=True) == 403, origin
        assert _ask(port, f"evil.example:{port}", f"http://{own}", websocket=True) == 403
    finally:
        replay.stop()


@pytest.mark.parametrize("host,origin,websocket,refused", [
    ("127.0.0.1:8080", None, False, False), ("LOCALHOST:8080", None, False, False),
    ("[::1]:8080", "http://[::1]:8080", True, False), ("127.0.0.1:8080", None, True, False),
    (None, None, False, True), ("127.0.0.1:8080:9", None, False, True),
    ("127.0.0.1:80a", None, False, True), ("evil:8080", None, False, True),
    ("127.0.0.1:8080", "file://", True, True), ("127.0.0.1:8080", "http://127.0.0.1", True, True),
])
def test_loopback_problem(host, origin, websocket, refused):
    from reachbot.replay.viewer import loopback_problem

    assert (loopback_problem(host, origin, 8080, websocket) is not None) == refused
