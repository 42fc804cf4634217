"""``reachbot animate`` and ``reachbot run --animate mp4``: a video of a run from its scene.

Frames are drawn with Pillow straight from the :class:`~reachbot.replay.scene.Scene` (the same
one the viewer and the HTML file draw) by one :class:`FrameRenderer` for both dimensions: a
orthographic view (a planar run from above, a 3D run from an elevation and azimuth) that
follows the body at the scale that holds the robot of every frame, the walls or the terrain,
anchors (numbered in a planned scenario), nominal (dashed) and actual paths, the body, the booms
coloured by load (tension blue, compression red; full colour at the run's largest load or the
force limit) or factor of safety, each boom's number, the grippers (filled: closed, hollow:
open, ringed in the boom's own colour), the active targets, a line of text (time, waypoint,
stage, least factor of safety, or that the log holds none) and the colour bar. Each frame is drawn at twice its
size and halved (anti-aliasing).

Timing: frame ``j`` shows the simulated instant ``t0 + j * speed / fps``; a video of a run of
``D`` simulated seconds has ``floor(D * fps / speed) + 1`` frames and lasts that many frames
divided by ``fps``. MP4 is H.264 (``libx264``, ``yuv420p``, ``+faststart``) through the ffmpeg
binary that the ``imageio-ffmpeg`` wheel ships; GIF is written by Pillow.

Every file carries "written by reachbot" (MP4: a ``comment`` tag in its ``moov`` box; GIF: its
comment), so that an existing file is replaced only if reachbot wrote it.
"""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import numpy as np

from reachbot.errors import InputError, OutputError
from reachbot.replay import style
from reachbot.replay.scene import Scene

SIGNATURE = "written by reachbot"
DEFAULT_FPS = 30
#: Simulated seconds per video second.
DEFAULT_SPEED = 10.0
DEFAULT_SIZE = (1280, 720)
FORMATS = ("mp4", "gif")
#: Largest number of frames a video may have.
MAX_FRAMES = 100_000
_SS = 2  # supersampling
#: Elevation and azimuth of the fixed view of a planar run (from above, x to the right) and of
#: a 3D run, degrees.
VIEW2 = (90.0, -90.0)
VIEW3 = (25.0, -60.0)
#: Most terrain faces drawn in a 3D video (a finer mesh is simplified).
MAX_VIDEO_FACES = 30_000
#: Heights of the caption band at the top and of the colour bar band at the bottom, pixels.
TOP, BAR = 40, 80
#: The share of the window (between the bands) the robot's largest extent fills.
FILL = 0.9
#: Most pixels of the background drawn once (at twice the frame size): a larger region is
#: drawn at a smaller scale.
MAX_BACKGROUND = 24_000_000


def frame_times(scene: Scene, fps: float, speed: float) -> np.ndarray:
    """The simulated instant of every video frame."""
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError("--fps", f"must be a positive number (got {fps!r})")
    if not (speed > 0 and math.isfinite(speed)):
        raise InputError("--speed", f"must be a positive number (got {speed!r})")
    n = int(math.floor(scene.duration * fps / speed + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise InputError("--speed", f"{n} frames at {fps:g} fps and {speed:g}x is more than "
                         f"{MAX_FRAMES}; give a larger --speed")
    return scene.t[0] + np.arange(n) * (speed / fps)


class FrameRenderer:
    """Draws frames of a scene, planar or 3D, as RGB NumPy arrays of ``size`` (width, height).

    One orthographic view for both dimensions: from ``view`` = (elevation, azimuth), degrees
    (matplotlib's convention; default :data:`VIEW2` from above for a planar scene, :data:`VIEW3`
    for a 3D one). The camera follows the body: its scale is the largest at which the body,
    the shoulders and the boom tips of every frame in ``rows`` (default all) fit the picture
    about the body (:meth:`Scene.robot_points <reachbot.replay.scene.Scene.robot_points>`,
    taken relative to the body), and each frame is the window of that size about the body.
    Drawn once into a background covering the region about the robot
    (:meth:`~reachbot.replay.scene.Scene.bounds`): the floor grid and the walls (the plane) or
    the terrain, faint, each face only from the side it faces (so the near wall of a tube or
    module is left out), the anchors on the faces drawn (numbered by their index in
    ``world.anchors`` when ``anchor_numbers``, by default in a planned scenario) and the
    nominal path. Per frame: the actual path, the targets, the body (a box at its attitude,
    the planar body a plate), the booms from their shoulders to their tips coloured by load or
    by factor of safety (``mode``; the load scaled by ``load_scale``, ``run`` or ``limit``,
    :func:`reachbot.replay.style.color_scale`), each boom's number on it, the grippers (filled
    closed, hollow open, ringed in the boom's own colour), a line of text and the colour bar.

    Raises
    ------
    reachbot.errors.InputError
        ``--color``: ``mode`` is ``fos`` and the log holds no factors of safety.
    """

    def __init__(self, scene: Scene, size=DEFAULT_SIZE, mode: str = "load", view=None,
                 load_scale: str = "run", rows=None, anchor_numbers: bool | None = None):
        from PIL import Image, ImageDraw, ImageFont

        from reachbot.replay.scene import BOX_CORNERS, simplify_mesh

        if mode == "fos" and not scene.fos_logged:
            raise InputError("--color", "this log holds no factors of safety (a plan, or a run "
                             "of an older version): colour the booms by load")
        if load_scale not in style.LOAD_SCALES:
            raise InputError("--load-scale", f"must be run or limit (got {load_scale!r})")
        self.scene, self.mode = scene, mode
        self.colors = style.color_scale(scene, mode, load_scale)
        self._full = style.color_scale(scene, "load", load_scale).scale
        self.w, self.h = size
        W, H = self.w * _SS, self.h * _SS
        self._Image, self._Draw = Image, ImageDraw
        el, az = (math.radians(float(v)) for v in (view or (VIEW2 if scene.dimension == 2
                                                            else VIEW3)))
        self._right = np.array([-math.sin(az), math.cos(az), 0.0])
        self._up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az),
                             math.cos(el)])
        self._toward = np.cross(self._right, self._up)  # towards the eye
        try:
            self.font = ImageFont.load_default(size=15 * _SS)
            self.small = ImageFont.load_default(size=12 * _SS)
            self.big = ImageFont.load_default(size=17 * _SS)
        except TypeError:  # Pillow < 10.1
            self.font = self.small = self.big = ImageFont.load_default()
        # the window: below the caption, above the colour bar; the robot of every frame in it
        top, bottom = TOP * _SS, BAR * _SS
        rows = np.arange(scene.n_frames) if rows is None else np.asarray(rows, int)
        rows = np.unique(rows[np.linspace(0, len(rows) - 1, min(len(rows), 600)).astype(int)])
        rel = np.concatenate([scene.robot_points(k) - scene.body[k, :3] for k in rows])
        u, v = rel @ self._right, rel @ self._up
        span_u = max(float(np.ptp(u)), 0.3) if len(u) else 1.0
        span_v = max(float(np.ptp(v)), 0.3) if len(v) else 1.0
        scale = FILL * min(W / span_u, (H - top - bottom) / span_v)
        # the robot's box about the body, centred in the window
        self._mid = (float((u.min() + u.max()) / 2) if len(u) else 0.0,
                     float((v.min() + v.max()) / 2) if len(v) else 0.0)
        self._window = (W, H, top + (H - top - bottom) / 2)
        # the background: the region about the robot, at that scale, at most MAX_BACKGROUND
        lo, hi = scene.bounds(margin=0.4)
        box = lo + (BOX_CORNERS + 1) / 2 * (hi - lo)
        bu, bv = box @ self._right, box @ self._up
        scale = min(scale, math.sqrt(MAX_BACKGROUND / max(np.ptp(bu) * np.ptp(bv), 1e-9)))
        self.scale = scale
        self._o = (-bu.min() * scale, bv.max() * scale)   # big-image pixel of world (0, 0, 0)
        BW, BH = int(math.ceil(np.ptp(bu) * scale)) + 1, int(math.ceil(np.ptp(bv) * scale)) + 1
        self._off = (0.0, 0.0)
        self.rings = [style.hex_rgb(c) for c in style.boom_identity_colors(scene.n_booms)]
        bg = Image.new("RGB", (BW, BH), style.BACKGROUND)
        d = ImageDraw.Draw(bg)
        if scene.dimension == 2:
            for gx in range(math.floor(lo[0]), math.ceil(hi[0]) + 1):
                d.line([self.px(gx, lo[1]), self.px(gx, hi[1])], fill=(222, 222, 218),
                       width=_SS)
            for gy in range(math.floor(lo[1]), math.ceil(hi[1]) + 1):
                d.line([self.px(lo[0], gy), self.px(hi[0], gy)], fill=(222, 222, 218),
                       width=_SS)
        for (ax, ay), (bx, by) in scene.walls:
            d.line([self.px(ax, ay), self.px(bx, by)], fill=style.WALL, width=5 * _SS)
        verts, faces = simplify_mesh(scene.vertices, scene.faces, MAX_VIDEO_FACES)
        tri = verts[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        cos = normal @ self._toward
        pu = (tri @ self._right) * scale + self._o[0]
        pv = self._o[1] - (tri @ self._up) * scale
        inside = ((pu.max(axis=1, initial=-1.0) >= 0) & (pu.min(axis=1, initial=BW + 1.0) <= BW)
                  & (pv.max(axis=1, initial=-1.0) >= 0)
                  & (pv.min(axis=1, initial=BH + 1.0) <= BH))
        shown = np.flatnonzero((cos > 0) & inside)
        depth = tri[shown].mean(axis=1) @ self._toward
        dark, light = np.array(style.TERRAIN_DARK, float), np.array(style.TERRAIN, float)
        back = np.array(style.BACKGROUND, float)
        for f in shown[np.argsort(depth)]:  # far first
            c = dark + (light - dark) * cos[f]
            c = tuple(int(round(x)) for x in c + (back - c) * 0.45)
            pts = list(zip(pu[f].tolist(), pv[f].tolist()))
            d.polygon(pts, fill=c, outline=c)
        self.faces_drawn = len(shown)
        r = max(3 * _SS, (0.04 if scene.dimension == 2 else 0.03) * scale)
        facing = scene.anchor_normals() @ self._toward > 0  # on the faces drawn
        self.anchor_numbers = (scene.kind == "plan") if anchor_numbers is None \
            else bool(anchor_numbers)
        #: Where each numbered anchor's number is drawn: (index, big-image x, y).
        self.anchor_labels = []
        for j in np.flatnonzero(facing):
            p = self.px(*scene.anchors[j])
            d.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r], fill=style.ANCHOR)
        if self.anchor_numbers:
            for j in np.flatnonzero(facing):
                p = self.px(*scene.anchors[j])
                d.text((p[0] + r + _SS, p[1] - r - _SS), str(j), fill=style.ANCHOR,
                       font=self.font, anchor="lb", stroke_width=2 * _SS,
                       stroke_fill=style.BACKGROUND)
                self.anchor_labels.append((int(j), p[0], p[1]))
        self._dashed(d, scene.nominal[:, :3], style.NOMINAL, 2 * _SS)
        self.background = bg
        idx = np.unique(np.linspace(0, scene.n_frames - 1, min(scene.n_frames, 4000)).astype(int))
        self._trail_rows = idx
        self._trail_px = [self.px(*scene.body[i, :3]) for i in idx]
        self._least = scene.least_fos()
        self._bar = self._colorbar()

    def window(self, k: int) -> tuple:
        """The big-image pixel of frame ``k``'s top-left corner (the camera follows the body:
        the robot's box about the body in the middle of the window below the caption)."""
        W, H, mid_v = self._window
        b = self.scene.body[k, :3]
        cu = (float(b @ self._right) + self._mid[0]) * self.scale + self._o[0]
        cv = self._o[1] - (float(b @ self._up) + self._mid[1]) * self.scale
        return (cu - W / 2, cv - mid_v)

    def frame_px(self, k: int, points) -> np.ndarray:
        """Pixels (x right, y down) of world points (m, shape (P, 3)) in the frame of scene
        row ``k`` as :meth:`render` returns it (its own size), shape (P, 2)."""
        ox, oy = self.window(k)
        p = np.asarray(points, float).reshape(-1, 3)
        x = (p @ self._right) * self.scale + self._o[0] - ox
        y = self._o[1] - (p @ self._up) * self.scale - oy
        return np.column_stack([x, y]) / _SS

    def _colorbar(self):
        """The colour bar (an RGB image at twice the frame size): the quantity and its unit, a
        gradient over its range, the ends and the scale."""
        Image, Draw = self._Image, self._Draw
        sc = self.colors
        w, h = min(self.w * _SS - 24 * _SS, 520 * _SS), (BAR - 8) * _SS
        img = Image.new("RGB", (w, h), (255, 255, 255))
        d = Draw.Draw(img)
        d.text((6 * _SS, 4 * _SS), f"boom colour: {sc.title}", fill=(30, 30, 30),
               font=self.small)
        x0, x1, y0, y1 = 6 * _SS, w - 6 * _SS, 20 * _SS, 32 * _SS
        lo, hi = sc.range
        for x in range(x0, x1):
            d.line([(x, y0), (x, y1)], fill=sc.color(lo + (hi - lo) * (x - x0) / (x1 - x0 - 1)))
        d.rectangle([x0, y0, x1 - 1, y1], outline=(120, 120, 120), width=_SS)
        ticks = sc.ticks()
        for j, (value, text) in enumerate(ticks):
            x = x0 + (x1 - 1 - x0) * (value - lo) / (hi - lo)
            d.line([(x, y1), (x, y1 + 3 * _SS)], fill=(60, 60, 60), width=_SS)
            a = "la" if j == 0 else "ra" if j == len(ticks) - 1 else "ma"
            d.text((x, y1 + 4 * _SS), text, fill=(30, 30, 30), font=self.small, anchor=a)
        d.text((x0, y1 + 20 * _SS), sc.note, fill=(90, 90, 90), font=self.small)
        return img

    def px(self, x, y, z=0.0):
        """Image coordinates (at twice the frame size) of the world point (x, y, z) in the
        frame last rendered (in the background while it is drawn)."""
        p = np.array([x, y, z], float)
        return (float(self._o[0] + p @ self._right * self.scale - self._off[0]),
                float(self._o[1] - p @ self._up * self.scale - self._off[1]))

    def _dashed(self, d, pts, fill, width, on=12.0, off=8.0):
        on, off = on * _SS, off * _SS
        for a, b in zip(pts[:-1], pts[1:]):
            p, q = np.array(self.px(*a)), np.array(self.px(*b))
            length = float(np.hypot(*(q - p)))
            s = 0.0
            while s < length:
                e = min(s + on, length)
                d.line([tuple(p + (q - p) * s / length), tuple(p + (q - p) * e / length)],
                       fill=fill, width=width)
                s = e + off

    def _body(self, d, k: int) -> None:
        from reachbot.replay.scene import BOX_FACES

        sc = self.scene
        if sc.dimension == 2:  # a plate
            d.polygon([self.px(*c) for c in sc.outline(k)], fill=style.BODY,
                      outline=style.BODY_EDGE, width=2 * _SS)
            return
        corners = sc.box_corners(k)
        centre = sc.body[k, :3]
        body, edge = np.array(style.BODY, float), np.array(style.BODY_EDGE, float)
        for face in BOX_FACES:
            c = corners[list(face)]
            normal = (c[0] + c[2]) / 2 - centre
            cos = float(normal @ self._toward) / max(float(np.linalg.norm(normal)), 1e-300)
            if cos <= 0:
                continue
            shade = edge + (body - edge) * (0.55 + 0.45 * cos)
            d.polygon([self.px(*q) for q in c], fill=tuple(int(round(x)) for x in shade),
                      outline=style.BODY_EDGE, width=2 * _SS)

    def caption(self, k: int) -> str:
        """The line of text of frame ``k``: name, time, waypoint, stage, least factor of
        safety (or that it was not logged)."""
        sc = self.scene
        w = int(sc.waypoint[k])
        when = f"stance {int(sc.t[k])}" if sc.kind == "plan" else f"t = {sc.t[k]:7.1f} s"
        least = float(self._least[k])
        if sc.kind == "plan":
            fos = ""
        elif not sc.fos_logged:
            fos = "    FoS not logged"
        elif math.isinf(least):
            fos = "    least FoS - (unloaded)"
        else:
            fos = f"    least FoS {least:.2f}"
        return (f"{sc.name}{'' if sc.dimension == 2 else ' (3D)'}    {when}    waypoint "
                f"{w}/{len(sc.waypoints)} ({'end-effector' if sc.stage[k] == 1 else 'body'})"
                f"{fos}")

    def render(self, k: int) -> np.ndarray:
        """Frame of scene row ``k``, shape (height, width, 3), uint8."""
        sc = self.scene
        ox, oy = self.window(k)
        img = self._Image.new("RGB", (self.w * _SS, self.h * _SS), style.BACKGROUND)
        img.paste(self.background, (int(round(-ox)), int(round(-oy))))
        self._off = (float(int(round(ox))), float(int(round(oy))))
        d = self._Draw.Draw(img)
        n = int(np.searchsorted(self._trail_rows, k, side="right"))
        trail = [(x - self._off[0], y - self._off[1]) for x, y in self._trail_px[:n]]
        trail.append(self.px(*sc.body[k, :3]))
        if len(trail) > 1:
            d.line(trail, fill=style.ACTUAL, width=2 * _SS)
        ref = sc.ref[k, :3]
        if np.all(np.isfinite(ref)):
            p, r = self.px(*ref), 7 * _SS
            d.line([(p[0] - r, p[1] - r), (p[0] + r, p[1] + r)], fill=style.TARGET, width=2 * _SS)
            d.line([(p[0] - r, p[1] + r), (p[0] + r, p[1] - r)], fill=style.TARGET, width=2 * _SS)
        ee = sc.ee_ref[k]
        if np.all(np.isfinite(ee)):
            p, r = self.px(*ee), max(8 * _SS, 0.07 * self.scale)
            d.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r], outline=style.TARGET,
                      width=2 * _SS)
        self._body(d, k)
        base = sc.base_points(k)
        for i in range(sc.n_booms):
            d.line([self.px(*base[i]), self.px(*sc.tips[k, i])],
                   fill=style.boom_color(sc, k, i, self.mode, self._full), width=4 * _SS)
        r = max(5 * _SS, 0.06 * self.scale)
        for i in range(sc.n_booms):
            p = self.px(*sc.tips[k, i])
            d.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r],
                      fill=style.GRIP_CLOSED if sc.attached[k, i] else style.GRIP_OPEN,
                      outline=self.rings[i], width=3 * _SS)
        for i, q in enumerate(sc.boom_label_points(k)):  # each boom's number on it
            if np.all(np.isfinite(q)):
                d.text(self.px(*q), str(i), fill=self.rings[i], font=self.big, anchor="mm",
                       stroke_width=2 * _SS, stroke_fill=(255, 255, 255))
        d.rectangle([0, 0, self.w * _SS, (TOP - 6) * _SS], fill=style.BACKGROUND)
        d.text((12 * _SS, 10 * _SS), self.caption(k), fill=(30, 30, 30), font=self.font)
        img.paste(self._bar, (12 * _SS, self.h * _SS - self._bar.height - 4 * _SS))
        img = img.reduce(_SS)
        return np.asarray(img)


def _mp4_is_ours(path: Path) -> bool:
    """Whether an MP4 file carries our signature in its ``moov`` box."""
    try:
        with open(path, "rb") as fh:
            while True:
                head = fh.read(8)
                if len(head) < 8:
                    return False
                size, kind = struct.unpack(">I4s", head)
                body = size - 8
                if size == 1:
                    body = struct.unpack(">Q", fh.read(8))[0] - 16
                elif size == 0:
                    return False
                if kind == b"moov":
                    return SIGNATURE.encode() in fh.read(min(body, 64 << 20))
                fh.seek(body, os.SEEK_CUR)
    except (OSError, struct.error):
        return False


def _gif_is_ours(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return SIGNATURE.encode() in fh.read(1 << 16)
    except OSError:
        return False


def check_video(path, field: str = "--output") -> tuple[Path, str]:
    """Check an output video place before rendering; return it and its format."""
    from reachbot.outputs import check_file

    p = Path(os.fsdecode(path))
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise OutputError(field, path, "must end in .mp4 or .gif")
    full = check_file(path, field, signature="")  # links, folders, writability
    if full.is_file() and full.stat().st_size:
        ours = _mp4_is_ours(full) if fmt == "mp4" else _gif_is_ours(full)
        if not ours:
            raise OutputError(field, path, "exists and was not written by reachbot; not "
                              "overwriting it")
    return full, fmt


def write_video(scene: Scene, path, *, fps: float = DEFAULT_FPS, speed: float = DEFAULT_SPEED,
                size=DEFAULT_SIZE, mode: str = "load", progress=None,
                field: str = "--output", load_scale: str = "run") -> dict:
    """Render ``scene`` to an MP4 (H.264) or GIF file, atomically.

    Parameters
    ----------
    mode : {"load", "fos"}
        The booms coloured by their axial load or their factor of safety.
    load_scale : {"run", "limit"}
        The load at full colour: the run's largest ``|tension|`` or the force limit.
    progress : callable or None
        ``progress(done, total)`` after every frame.

    Returns
    -------
    dict
        ``path``, ``frames``, ``fps``, ``duration`` (s of video) and ``bytes``.
    """
    full, fmt = check_video(path, field)
    times = frame_times(scene, fps, speed)
    w, h = (int(v) for v in size)
    if fmt == "mp4" and (w % 16 or h % 16):
        raise InputError("--size", "width and height must be multiples of 16")
    rows = [scene.frame_at(t) for t in times]
    renderer = FrameRenderer(scene, (w, h), mode, load_scale=load_scale, rows=rows)
    from reachbot.outputs import atomic_file

    with atomic_file(path, field, signature="", suffix=f".{fmt}") as tmp:   # mkdir -p
        if fmt == "mp4":
            _write_mp4(renderer, rows, tmp, fps, progress)
        else:
            _write_gif(renderer, rows, tmp, fps, progress)
    return {"path": full, "frames": len(rows), "fps": fps, "duration": len(rows) / fps,
            "bytes": full.stat().st_size}


def _write_mp4(renderer, rows, path: Path, fps, progress) -> None:
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(
        str(path), (renderer.w, renderer.h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
        quality=None, bitrate=None, macro_block_size=16, ffmpeg_log_level="error",
        output_params=["-crf", "23", "-preset", "veryfast", "-movflags", "+faststart",
                       "-metadata", f"comment={SIGNATURE}", "-f", "mp4"])
    writer.send(None)
    try:
        for j, k in enumerate(rows):
            writer.send(np.ascontiguousarray(renderer.render(k)))
            if progress is not None:
                progress(j + 1, len(rows))
    finally:
        writer.close()


def _write_gif(renderer, rows, path: Path, fps, progress) -> None:
    from PIL import Image

    frames = []
    for j, k in enumerate(rows):
        frames.append(Image.fromarray(renderer.render(k)))
        if progress is not None:
            progress(j + 1, len(rows))
    palette = frames[-1].quantize(colors=96)
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    images[0].save(path, format="gif", save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0, comment=SIGNATURE)


__all__ = ["DEFAULT_FPS", "DEFAULT_SPEED", "FORMATS", "FrameRenderer", "VIEW2", "VIEW3",
           "check_video", "frame_times", "write_video"]
