"""``reachbot view``: an interactive 3D replay of a run in the browser, served by viser.

Why viser: it is a pip-installable package whose wheel carries its built web client (three.js,
WebGL), so a replay needs no Node build, no CDN and no display on the machine that runs it; the
scene (boxes, spheres, line segments) and the controls (sliders, buttons, dropdowns, markdown)
are driven from Python over a websocket, and the scene is the same :class:`~reachbot.replay.
scene.Scene` the HTML file and the video draw.

The page shows one scene for both dimensions: the floor grid and the walls (thin vertical strips
standing on z = 0) of a planar run, or the terrain mesh of a 3D one (at most
:data:`MAX_VIEW_FACES` faces, simplified beyond; drawn from the side it faces, so that from
outside a tube or module the near wall is left out and the robot is seen inside); the anchors,
the body box at its attitude, each boom from its shoulder (marked in the boom's figure colour)
to its tip coloured by its load
(tension blue, compression red, intensity by load) or by its factor of safety, the grippers
(dark: closed, white: open), the nominal path through the waypoints' body targets, the actual
path, and the active body and tip targets; each boom's number (from 0, the order of
``[[robot.booms]]``) on the boom and, in a planned scenario (or when asked), each anchor's
index in ``world.anchors`` beside it (the numbers ``start.grasp`` takes); a colour bar that says
what the boom colours measure, in which unit and over which range (:func:`colorbar_html`; the
load by default scaled to the run's largest ``|tension|``, or to the force limit). The first
camera looks at the body of the first frame from :data:`~reachbot.replay.scene.DEFAULT_VIEW`,
at the distance that shows the body and every boom tip (:func:`first_camera`). Controls: a timeline slider, play / pause, playback
speed, jump to a waypoint, colouring, load scale, anchor numbers, and a panel with time, waypoint, stage, body position, the
least factor of safety and, per boom, the joint efforts against their own limits, the grip, the
tension, the factor of safety and the grip margin (:func:`panel_markdown`). A log without
factors of safety (an older run) says so, and offers colouring by load only.

The server listens on 127.0.0.1 only, and answers only requests addressed to the loopback
(:func:`loopback_problem`): a ``Host`` other than ``127.0.0.1``, ``localhost`` or ``[::1]`` (a
DNS-rebinding page) and a websocket ``Origin`` other than this server's own page (any web page
the user visits while ``view`` runs) get ``403 Forbidden``, so that no other page can read or
drive the replay. viser 1.1 has no option to filter requests: the check is added to the
``process_request`` hook that viser passes to ``websockets``' ``serve`` while the server starts
(:func:`_loopback_only`); where that hook is not reached (another viser), the viewer says so
on standard error and relies on the loopback binding alone. A busy port is refused before
anything starts (:class:`PortBusy`): viser itself would silently move to the next free port.
"""

from __future__ import annotations

import contextlib
import errno
import io
import math
import socket
import threading
import time

import numpy as np

from reachbot.replay import style
from reachbot.replay.scene import Scene, planar_heading, yaw_quaternions

HOST = "127.0.0.1"
DEFAULT_PORT = 8080
#: Frames per simulated second the viewer keeps (a smaller scene, and smooth enough).
VIEW_FPS = 50.0
#: Redraws per wall-clock second while playing.
PLAY_RATE = 20.0
SPEEDS = ("1", "2", "5", "10", "20", "50", "100")
#: Most terrain faces sent to the browser (a finer mesh is simplified).
MAX_VIEW_FACES = 100_000
#: Terrain opacity (its colour is :data:`reachbot.replay.style.TERRAIN`).
TERRAIN_OPACITY = 0.45
#: The first camera's vertical field of view, rad, and the share of it the robot fills.
VIEW_FOV = math.radians(50.0)
VIEW_FILL = 0.7


def first_camera(scene: Scene) -> dict:
    """The viewer's first camera: ``look_at`` the body at frame 0, from
    :data:`~reachbot.replay.scene.DEFAULT_VIEW`, at the distance where the body, the shoulders
    and every boom tip of frame 0 fill :data:`VIEW_FILL` of the vertical field of view
    ``fov`` (rad) or less (:func:`~reachbot.replay.scene.fit_distance`; a view at least as
    wide as it is high shows them all); ``position`` and ``up`` (z), world frame, m."""
    from reachbot.replay.scene import DEFAULT_VIEW, fit_distance, orbit_basis

    yaw, pitch = DEFAULT_VIEW[scene.dimension]
    centre = scene.body[0, :3].astype(float)
    dist = fit_distance(scene.robot_points(0), centre, yaw, pitch,
                        VIEW_FILL * math.tan(VIEW_FOV / 2))
    forward, _, _ = orbit_basis(yaw, pitch)
    return {"look_at": tuple(float(v) for v in centre),
            "position": tuple(float(v) for v in centre - dist * forward),
            "up": (0.0, 0.0, 1.0), "fov": VIEW_FOV}


def colorbar_html(scale) -> str:
    """The colour bar of a :class:`~reachbot.replay.style.ColorScale` as HTML (the viewer's
    panel): the quantity and its unit, a gradient over its range, the ends and the scale."""
    import html

    lo, hi = scale.range
    stops = ", ".join(f"{c} {100 * (v - lo) / (hi - lo):.1f}%" for v, c in scale.stops())
    ticks = scale.ticks()
    return ('<div class="reachbot-colorbar" style="font-size:12px;margin:2px 0">'
            f'<b>boom colour: {html.escape(scale.title)}</b>'
            f'<div style="height:12px;border:1px solid #999;margin:3px 0;'
            f'background:linear-gradient(to right, {stops})"></div>'
            '<div style="display:flex;justify-content:space-between">'
            + "".join(f"<span>{html.escape(text)}</span>" for _, text in ticks)
            + f'</div><div style="color:#555">{html.escape(scale.note)}</div></div>')


class PortBusy(OSError):
    """The port is taken by another program."""


#: Host names a request to the viewer may be addressed to.
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")


def _split_host(value: str):
    """``(name, port)`` of a ``Host`` header or an origin's authority (port ``None`` if none,
    ``-1`` if not a number)."""
    value = value.strip().lower()
    if value.startswith("["):                        # [::1]:8080
        name, _, rest = value[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else None
    else:
        name, sep, port = value.rpartition(":")
        if not sep or ":" in name:                   # no port (or a bare IPv6 address)
            name, port = value, None
    if port is None or port == "":
        return name, None
    return name, int(port) if port.isdigit() else -1


def loopback_problem(host: str | None, origin: str | None, port: int,
                     websocket: bool) -> str | None:
    """Why a request to the viewer on ``port`` must be refused, or ``None``.

    The ``Host`` header must name the loopback (:data:`LOOPBACK_NAMES`) and this port; a
    websocket handshake's ``Origin``, where the client sends one (a browser always does), must
    be this server's own page, ``http://<loopback name>:<port>``.
    """
    if host is None:
        return "no Host header"
    name, given = _split_host(host)
    if name not in LOOPBACK_NAMES or (80 if given is None else given) != port:
        return f"Host {host!r} is not this viewer on the loopback"
    if websocket and origin is not None:
        scheme, sep, authority = origin.strip().lower().partition("://")
        o_name, o_port = _split_host(authority) if sep else (None, None)
        if scheme != "http" or o_name not in LOOPBACK_NAMES or (80 if o_port is None
                                                                else o_port) != port:
            return f"Origin {origin!r} is not this viewer's page"
    return None


@contextlib.contextmanager
def _loopback_only(port: int, hooked: list):
    """While viser starts its server: every request it will serve is first checked by
    :func:`loopback_problem` (``403 Forbidden`` when refused). ``hooked`` gets ``True`` once
    the check is in place."""
    import http

    from websockets.asyncio import server as ws_server

    real = ws_server.serve

    def serve(*args, process_request=None, **kwargs):
        def checked(connection, request):
            headers = request.headers
            websocket = headers.get("Upgrade", "").lower() == "websocket"
            problem = loopback_problem(headers.get("Host"), headers.get("Origin"), port,
                                       websocket)
            if problem:
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"{problem}\n")
            return process_request(connection, request) if process_request else None

        hooked.append(True)
        return real(*args, process_request=checked, **kwargs)

    ws_server.serve = serve
    try:
        yield
    finally:
        ws_server.serve = real


def check_port(port: int, host: str = HOST) -> None:
    """Raise :class:`PortBusy` if ``host:port`` cannot be bound now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                raise PortBusy(exc.errno, f"port {port} on {host} is in use") from None
            raise


def _rgb(c) -> tuple:
    return tuple(int(v) for v in c)


class Replay:
    """A viser server showing one scene (start with :meth:`start`, stop with :meth:`stop`)."""

    def __init__(self, scene: Scene, port: int = DEFAULT_PORT, host: str = HOST,
                 runs=None, current: str | None = None, load=None, load_scale: str = "run"):
        """``runs``: ``(label, path)`` of the run folders to pick from (a folder of runs), with
        ``current`` the label of ``scene``; ``load(path)`` gives the scene of a picked run
        (default :func:`~reachbot.replay.scene.load_scene`; a study's runs are simulated again,
        :func:`reachbot.replay.study.study_scene`); ``load_scale`` the first scale of the load
        colours (``run``: the run's largest ``|tension|``; ``limit``: the force limit)."""
        if load_scale not in style.LOAD_SCALES:
            raise ValueError(f"load_scale must be one of {style.LOAD_SCALES} "
                             f"(got {load_scale!r})")
        self.load_scale = load_scale
        self.port, self.host = port, host
        self.server = None
        self.runs = list(runs or [])
        self.current = current
        self.load = load
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = None
        self._set_scene(scene)

    def _set_scene(self, scene: Scene) -> None:
        self.full = scene
        self.scene = scene if scene.kind == "plan" else scene.decimate(VIEW_FPS)
        self.playing = False
        self.frame = -1
        self._sim_time = float(self.scene.t[0])
        self._least = self.scene.least_fos()
        # the scales of the whole run (its largest load, not the decimated frames' largest)
        self.scales = {b: style.color_scale(scene, "load", b) for b in style.LOAD_SCALES}
        self.scales["fos"] = style.color_scale(scene, "fos")

    def color_scale(self):
        """The :class:`~reachbot.replay.style.ColorScale` of the booms as now chosen."""
        if self.g_mode.value == "fos":
            return self.scales["fos"]
        return self.scales[self.g_scale.value]

    def switch(self, label: str) -> bool:
        """Show the run ``label`` of :attr:`runs` instead; ``False`` (and a note in the panel)
        if its folder cannot be read."""
        from reachbot.errors import InputError
        from reachbot.replay.scene import load_scene

        path = dict(self.runs).get(label)
        if path is None or label == self.current:
            return False
        if self.load is not None:
            self.g_panel.content = f"simulating {_md(label)} ..."
        try:
            scene = (self.load or load_scene)(path)
        except InputError as exc:
            self.g_panel.content = f"**cannot open {_md(label)}**: {_md(exc)}"
            return False
        with self._lock:
            self.current = label
            self._set_scene(scene)
            self.server.scene.reset()
            self.server.gui.reset()
            self._static()
            self._gui()
            self.show(0)
        return True

    # --- set-up -------------------------------------------------------------------------------

    def start(self) -> "Replay":
        import viser

        check_port(self.port, self.host)
        hooked: list = []
        with contextlib.redirect_stdout(io.StringIO()), _loopback_only(self.port, hooked):
            # (viser's banner silenced: we print our own line)
            self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False,
                                            label=f"reachbot: {self.scene.name}")
        self.filtered = bool(hooked)
        if not self.filtered:
            from reachbot.console import line

            line(f"warning: this viser ({viser.__version__}) cannot be made to check the Host "
                 "and Origin of requests; the viewer relies on listening on 127.0.0.1 alone")
        if self.server.get_port() != self.port:  # taken between our check and viser's bind
            self.server.stop()
            raise PortBusy(errno.EADDRINUSE, f"port {self.port} on {self.host} is in use")
        self._static()
        self._gui()
        self.show(0)
        self._thread = threading.Thread(target=self._play_loop, name="replay-play", daemon=True)
        self._thread.start()
        return self

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def _static(self) -> None:
        """The parts of the scene that do not move: the floor grid and walls (the plane) or the
        terrain, the anchors, the paths; and the handles of the robot and the targets."""
        from reachbot.replay.scene import simplify_mesh

        sc, s = self.scene, self.server.scene
        s.set_up_direction("+z")
        lo, hi = sc.bounds()
        cam = first_camera(sc)
        self.server.initial_camera.fov = cam["fov"]
        self.server.initial_camera.look_at = cam["look_at"]
        self.server.initial_camera.position = cam["position"]
        self.server.initial_camera.up_direction = cam["up"]
        if sc.dimension == 2:
            s.add_grid("/floor", width=float(hi[0] - lo[0]), height=float(hi[1] - lo[1]),
                       position=(float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2, -0.002),
                       cell_size=0.5, section_size=1.0)
        for j, ((ax, ay), (bx, by)) in enumerate(sc.walls):
            length = math.hypot(bx - ax, by - ay)
            if length <= 0:
                continue
            s.add_box(f"/walls/{j}", color=style.WALL, dimensions=(length, 0.02, 0.25),
                      position=((ax + bx) / 2, (ay + by) / 2, 0.125),
                      wxyz=tuple(float(v) for v in yaw_quaternions(math.atan2(by - ay, bx - ax))),
                      opacity=0.5, cast_shadow=False)
        if len(sc.faces):
            vertices, faces = simplify_mesh(sc.vertices, sc.faces, MAX_VIEW_FACES)
            self.h_terrain = s.add_mesh_simple(
                "/terrain", vertices=vertices.astype(np.float32), faces=faces.astype(np.uint32),
                color=style.TERRAIN, opacity=TERRAIN_OPACITY, flat_shading=True, side="front",
                cast_shadow=False, receive_shadow=False)
        if len(sc.anchors):
            s.add_point_cloud("/anchors", points=sc.anchors.astype(np.float32),
                              colors=style.ANCHOR, point_size=0.08 if sc.dimension == 2 else 0.04,
                              point_shape="circle")
        lift = np.array([0.0, 0.0, 0.004 if sc.dimension == 2 else 0.0])  # above the grid
        if len(sc.nominal) > 1:
            seg = np.stack([sc.nominal[:-1, :3], sc.nominal[1:, :3]], axis=1) + lift
            s.add_line_segments("/paths/nominal", points=seg.astype(np.float32),
                                colors=style.NOMINAL, thickness=0.008)
        if sc.kind == "run" and sc.n_frames > 1:
            idx = np.unique(np.linspace(0, sc.n_frames - 1, min(sc.n_frames, 2000)).astype(int))
            p = sc.body[idx, :3]
            seg = np.stack([p[:-1], p[1:]], axis=1) + 1.5 * lift
            s.add_line_segments("/paths/actual", points=seg.astype(np.float32),
                                colors=style.ACTUAL, thickness=0.01)
        n = sc.n_booms
        self.h_body = s.add_box("/robot/body", color=style.BODY, dimensions=sc.box_size)
        self.h_booms = s.add_line_segments("/robot/booms", points=np.zeros((n, 2, 3), np.float32),
                                           colors=np.zeros((n, 2, 3), np.uint8),
                                           thickness=0.04 if sc.dimension == 2 else 0.03)
        self.h_grips = [s.add_icosphere(f"/robot/grip{i}", radius=0.05 if sc.dimension == 2
                                        else 0.04, color=style.GRIP_CLOSED, subdivisions=2)
                        for i in range(n)]
        # which boom is which: a marker on each shoulder in the boom's figure colour
        self.h_shoulders = [s.add_icosphere(f"/robot/shoulder{i}", radius=0.03,
                                            color=style.hex_rgb(c), subdivisions=1)
                            for i, c in enumerate(style.boom_identity_colors(n))]
        # the numbers: each boom's on the boom, each anchor's (its index) beside it
        self.h_boom_labels = [s.add_label(f"/robot/label{i}", str(i), anchor="center-center",
                                          font_screen_scale=1.3) for i in range(n)]
        self.h_anchor_labels = [s.add_label(f"/anchor_labels/{j}", str(j),
                                            position=tuple(float(v) for v in a),
                                            anchor="bottom-left", visible=False)
                                for j, a in enumerate(sc.anchors)]
        self.h_ref = s.add_icosphere("/targets/body", radius=0.04, color=style.TARGET,
                                     subdivisions=1)
        self.h_ee_ref = s.add_icosphere("/targets/tip", radius=0.07, color=style.TARGET,
                                        subdivisions=1, opacity=0.6)

    def _gui(self) -> None:
        sc, g = self.scene, self.server.gui
        # no share button: it would ask viser's tunnel service for a public URL
        g.configure_theme(show_share_button=False, control_width="large")
        if self.runs:
            labels = [label for label, _ in self.runs]
            self.g_run = g.add_dropdown("run", labels, initial_value=self.current or labels[0])

            @self.g_run.on_update
            def _(_event) -> None:
                self.switch(self.g_run.value)
        kind = "planned scenario (stances, no motion)" if sc.kind == "plan" else \
            f"run: {sc.status}"
        g.add_markdown(f"**{_md(sc.name)}** - {_md(kind)}" + (
            f"\n\n{_md(sc.message)}" if sc.message and sc.kind == "run" else ""))
        step = 1.0 if sc.kind == "plan" else max(round(1.0 / VIEW_FPS, 3), 0.001)
        self.g_time = g.add_slider("time (s)" if sc.kind == "run" else "stance",
                                   min=float(sc.t[0]), max=float(max(sc.t[-1], sc.t[0] + step)),
                                   step=step, initial_value=float(sc.t[0]))
        self.g_play = g.add_button("play / pause")
        self.g_speed = g.add_dropdown("speed (x)", SPEEDS, initial_value="10")
        options = ["-"] + [_waypoint_label(w, sc.dimension) for w in sc.waypoints]
        self.g_wp = g.add_dropdown("jump to waypoint", options, initial_value="-")
        # a log without factors of safety (a plan, an older run): by load only
        modes = ("load", "fos") if sc.fos_logged else ("load",)
        self.g_mode = g.add_dropdown("booms coloured by", modes, initial_value="load")
        self.g_scale = g.add_dropdown("load scale", style.LOAD_SCALES,
                                      initial_value=self.load_scale)
        self.g_anchors = g.add_checkbox("anchor numbers", initial_value=sc.kind == "plan")
        self.g_bar = g.add_html(colorbar_html(self.color_scale()))
        self.g_panel = g.add_markdown("")
        self._anchor_numbers()

        @self.g_time.on_update
        def _(_event) -> None:
            if not self._setting:
                self.playing = False
                self._sim_time = float(self.g_time.value)
                self.show(self.scene.frame_at(self._sim_time))

        @self.g_play.on_click
        def _(_event) -> None:
            with self._lock:
                if not self.playing and self.frame >= self.scene.n_frames - 1:
                    self._sim_time = float(self.scene.t[0])
                self.playing = not self.playing

        @self.g_wp.on_update
        def _(_event) -> None:
            value = self.g_wp.value
            for w in sc.waypoints:
                if _waypoint_label(w, sc.dimension) == value and w.get("start") is not None:
                    self.playing = False
                    self.seek(w["start"])

        @self.g_mode.on_update
        @self.g_scale.on_update
        def _(_event) -> None:
            self.g_bar.content = colorbar_html(self.color_scale())
            self.show(self.frame, force=True)

        @self.g_anchors.on_update
        def _(_event) -> None:
            self._anchor_numbers()

    def _anchor_numbers(self) -> None:
        for h in self.h_anchor_labels:
            h.visible = bool(self.g_anchors.value)

    _setting = False

    # --- drawing ------------------------------------------------------------------------------

    def seek(self, t: float) -> None:
        """Show the frame at simulated time ``t`` and move the slider there."""
        with self._lock:
            self._sim_time = float(t)
            self.show(self.scene.frame_at(t))

    def show(self, k: int, force: bool = False) -> None:
        """Draw frame ``k``: the body at its pose, the booms from their shoulders to their tips
        in the chosen colouring, the grippers, the targets, the panel and the slider."""
        sc = self.scene
        k = min(max(int(k), 0), sc.n_frames - 1)
        with self._lock:
            if k == self.frame and not force:
                return
            self.frame = k
            pose = sc.body[k]
            self.h_body.position = tuple(float(v) for v in pose[:3])
            self.h_body.wxyz = tuple(float(v) for v in pose[3:7] / np.linalg.norm(pose[3:7]))
            base = sc.base_points(k)
            mode = self.g_mode.value
            full = self.scales[self.g_scale.value].scale
            labels = sc.boom_label_points(k)
            n = sc.n_booms
            pts = np.zeros((n, 2, 3), np.float32)
            cols = np.zeros((n, 2, 3), np.uint8)
            for i in range(n):
                pts[i, 0] = base[i]
                pts[i, 1] = sc.tips[k, i]
                cols[i] = style.boom_color(sc, k, i, mode, full)
                if np.all(np.isfinite(labels[i])):
                    self.h_boom_labels[i].position = tuple(float(v) for v in labels[i])
                grip = self.h_grips[i]
                grip.position = tuple(float(v) for v in sc.tips[k, i])
                grip.color = style.GRIP_CLOSED if sc.attached[k, i] else style.GRIP_OPEN
                self.h_shoulders[i].position = tuple(float(v) for v in base[i])
            self.h_booms.points = pts
            self.h_booms.colors = cols
            ref = sc.ref[k, :3]
            self.h_ref.visible = bool(np.all(np.isfinite(ref)))
            if self.h_ref.visible:
                self.h_ref.position = tuple(float(v) for v in ref)
            ee = sc.ee_ref[k]
            self.h_ee_ref.visible = bool(np.all(np.isfinite(ee)))
            if self.h_ee_ref.visible:
                self.h_ee_ref.position = tuple(float(v) for v in ee)
            self._panel_and_slider(k)

    def _panel_and_slider(self, k: int) -> None:
        sc = self.scene
        self.g_panel.content = panel_markdown(sc, k, self._least)
        self._setting = True
        try:
            self.g_time.value = float(sc.t[k])
        finally:
            self._setting = False

    def _play_loop(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(1.0 / PLAY_RATE):
            now = time.perf_counter()
            dt, last = now - last, now
            if not self.playing:
                continue
            with self._lock:
                speed = float(self.g_speed.value)
                if self.scene.kind == "plan":
                    speed *= 0.1
                self._sim_time += dt * speed
                k = self.scene.frame_at(self._sim_time)
                if self._sim_time >= self.scene.t[-1]:
                    k, self.playing = self.scene.n_frames - 1, False
                self.show(k)

    def wait(self) -> None:
        """Block until :meth:`stop` (or an interrupt)."""
        while not self._stop.wait(0.5):
            pass

    def stop(self) -> None:
        self._stop.set()
        if self.server is not None:
            self.server.stop()
            self.server = None


def _md(text) -> str:
    """User text shown literally in markdown."""
    out = []
    for ch in str(text):
        out.append("\\" + ch if ch in "\\`*_{}[]()#+-.!|<>~" else ch)
    return "".join(out)


def _waypoint_label(w: dict, dimension: int) -> str:
    if w["kind"] == "body" and dimension == 2:
        x, y = w["target"][:2]
        phi = float(planar_heading(np.asarray(w["target"][3:7])))
        return f"{w['number']}: body to ({x:.2f}, {y:.2f}, {phi:.2f})"
    if w["kind"] == "body":
        x, y, z = w["target"][:3]
        return f"{w['number']}: body to ({x:.2f}, {y:.2f}, {z:.2f})"
    return f"{w['number']}: boom {w['boom']} to anchor {w['anchor']}"


def _num(v, digits=2) -> str:
    return f"{v:.{digits}f}" if v is not None and math.isfinite(v) else "-"


def least_fos_text(sc: Scene, k: int, least=None) -> str:
    """The least factor of safety at frame ``k`` as the replays say it: its value and boom,
    ``unloaded``, ``not logged`` (a log without factors of safety) or ``not simulated`` (a
    plan)."""
    if sc.kind == "plan":
        return "not simulated"
    if not sc.fos_logged:
        return "not logged"
    value = float((sc.least_fos() if least is None else least)[k])
    if not math.isfinite(value):
        return "unloaded"
    return f"{_num(value)} (boom {int(np.nanargmin(sc.fos[k]))})"


def panel_markdown(sc: Scene, k: int, least_fos=None) -> str:
    """The state panel at frame ``k``: time, waypoint, stage, body position (and heading in the
    plane), least factor of safety; per boom its joint efforts against their limits (the
    planar pivot's torque and the force; in 3D both torques and the force), grip, tension,
    factor of safety and grip margin."""
    w = int(sc.waypoint[k])
    wp = next((q for q in sc.waypoints if q["number"] == w), None)
    when = f"stance {int(sc.t[k])}" if sc.kind == "plan" else f"{sc.t[k]:.2f} s"
    x, y, z = (float(v) for v in sc.body[k, :3])
    where = (f"({_num(x)}, {_num(y)}) m, heading {_num(sc.heading(k), 3)} rad"
             if sc.dimension == 2 else f"({_num(x)}, {_num(y)}, {_num(z)}) m")
    # the effort columns: label, per-frame values, column of sc.effort
    efforts = ([("force N", sc.force, 2), ("torque N m", sc.torque, 0)] if sc.dimension == 2
               else [("az. N m", sc.torque, 0), ("el. N m", sc.torque_el, 1),
                     ("force N", sc.force, 2)])
    same = bool(np.all(sc.effort[:, [c for _, _, c in efforts]]
                       == sc.effort[:1, [c for _, _, c in efforts]]))
    heads = [f"{label} / {float(sc.effort[0, c]):g}" if same else label
             for label, _, c in efforts]
    lines = [f"**time** {when}  ",
             f"**waypoint** {_md(_waypoint_label(wp, sc.dimension)) if wp else 'start'} "
             f"({w} of {len(sc.waypoints)})  ",
             f"**stage** {'end-effector' if sc.stage[k] == 1 else 'body'}  ",
             f"**body** {where}  ",
             f"**least factor of safety** {least_fos_text(sc, k, least_fos)}",
             "",
             "| boom | " + " | ".join(heads) + " | grip | tension N | FoS | margin N |",
             "|---" * (len(heads) + 5) + "|"]
    for i in range(sc.n_booms):
        cells = []
        for _, values, c in efforts:
            v, lim = float(values[k, i]), float(sc.effort[i, c])
            cells.append(f"{_num(v)} ({_pct(v, lim)}{'' if same else f' of {lim:g}'})")
        fos = float(sc.fos[k, i])
        fos_cell = "n/a" if not sc.fos_logged else ("inf" if fos == math.inf else _num(fos))
        lines.append(f"| {i} | " + " | ".join(cells) + f" | "
                     f"{'closed' if sc.attached[k, i] else 'open'} | "
                     f"{_num(float(sc.tension[k, i]))} | {fos_cell} | "
                     f"{_num(float(sc.grip_margin[k, i]), 1)} |")
    if not sc.fos_logged and sc.kind == "run":
        lines += ["", "this run's log holds no factors of safety (written by an older version)"]
    return "\n".join(lines)


def _pct(v: float, limit: float) -> str:
    if not math.isfinite(v) or limit <= 0:
        return "-"
    return f"{100 * abs(v) / limit:.0f}%"


__all__ = ["DEFAULT_PORT", "HOST", "PortBusy", "Replay", "check_port", "colorbar_html",
           "first_camera", "least_fos_text", "panel_markdown"]
