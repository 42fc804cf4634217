"""Colours shared by the viewer, the HTML replay and the video (the HTML file's JavaScript
repeats :func:`load_color` and :func:`fos_color`; ``tests/replay`` checks they agree).

- **Load**: a boom in tension is blue, in compression red; the colour runs from a pale grey at
  no load to full blue / red at the load scale (:func:`color_scale`): by default the run's
  largest axial load (``run``: a run whose loads stay under 1 N is not all one grey), or the
  prismatic force limit (``limit``: a massless boom carries its efforts, so its axial load is
  bounded by the limit). An unknown load (an older run) is grey.
- **Factor of safety**: green at 4 or more, through yellow at 2, to red at 1 or less; an
  unloaded boom (infinite factor) is green.
- **Which boom**: each boom's own colour, the figures' (:func:`reachbot.palette.boom_color`,
  which imports no matplotlib), rings its gripper, colours its number (from 0, the order of
  ``[[robot.booms]]`` and of the summaries) and marks its row in the panels.

Every replay states its colours with a colour bar made from one :class:`ColorScale`: what the
colour measures, its unit, its range and, for the load, where the scale comes from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reachbot.palette import boom_colors

#: The body (the paper's yellow, as the figures), its outline, paths, walls, anchors.
BODY = (0xE0, 0xA8, 0x00)
BODY_EDGE = (0x7A, 0x5C, 0x00)
NOMINAL = (0xE0, 0xA8, 0x00)
ACTUAL = (0x7A, 0x5C, 0x00)
WALL = (0x8C, 0x8C, 0x8C)
ANCHOR = (0x26, 0x26, 0x26)
TARGET = (0x00, 0x9E, 0x73)
GRIP_CLOSED = (0x22, 0x22, 0x22)
GRIP_OPEN = (0xFF, 0xFF, 0xFF)
BACKGROUND = (0xF4, 0xF4, 0xF2)
UNLOADED = (0xB4, 0xB4, 0xB4)
TENSION = (0x1F, 0x4E, 0xD8)
COMPRESSION = (0xD7, 0x26, 0x1E)
#: The terrain of a 3D run (drawn faint, lit by the view direction).
TERRAIN = (0xC8, 0xC4, 0xBC)
TERRAIN_DARK = (0x8C, 0x88, 0x80)


def _mix(a, b, s):
    return tuple(int(round(x + (y - x) * s)) for x, y in zip(a, b))


def load_color(tension: float, limit: float) -> tuple:
    """RGB 0..255 of a boom carrying ``tension`` (N, positive pulling)."""
    if tension is None or not math.isfinite(tension):
        return UNLOADED
    s = min(abs(tension) / max(limit, 1e-12), 1.0) ** 0.5
    return _mix(UNLOADED, TENSION if tension >= 0 else COMPRESSION, s)


def fos_color(fos: float) -> tuple:
    """RGB 0..255 of a boom with factor of safety ``fos``."""
    if fos is None or math.isnan(fos):
        return UNLOADED
    green, yellow, red = (0x1A, 0x98, 0x50), (0xF0, 0xC0, 0x20), (0xD7, 0x26, 0x1E)
    if fos >= 4:
        return green
    if fos >= 2:
        return _mix(yellow, green, (fos - 2) / 2)
    if fos > 1:
        return _mix(red, yellow, fos - 1)
    return red


def boom_color(scene, k: int, i: int, mode: str = "load", scale: float | None = None) -> tuple:
    """Colour of boom ``i`` at frame ``k`` of a scene, by ``load`` (full colour at ``scale``
    N, default the force limit) or ``fos``."""
    if mode == "fos" and scene.fos_logged:
        return fos_color(float(scene.fos[k, i]))
    return load_color(float(scene.tension[k, i]),
                      scene.force_limit if scale is None else float(scale))


#: Where the load colours' scale comes from: the run's largest axial load, or the force limit.
LOAD_SCALES = ("run", "limit")
#: The factors of safety a colour bar spans (red at the first or less, green at the last or
#: more; :func:`fos_color`).
FOS_RANGE = (1.0, 4.0)


def run_load(scene) -> float:
    """The largest axial load ``|tension|`` of any boom at any frame of ``scene``, N (NaN if
    none is logged: a plan, an older run)."""
    t = np.abs(np.asarray(scene.tension, float))
    t = t[np.isfinite(t)]
    return float(t.max()) if t.size else math.nan


def _g(v: float) -> str:
    return f"{v:.3g}"


@dataclass(frozen=True)
class ColorScale:
    """What the boom colours of a replay measure, and the colour bar that says it.

    Attributes
    ----------
    mode : {"load", "fos"}
        Axial load or factor of safety.
    scale : float
        Load mode: the axial load drawn at full colour, N (the bar spans ``-scale`` ..
        ``scale``, compression .. tension); fos mode: NaN (the bar spans :data:`FOS_RANGE`).
    basis : {"run", "limit"}
        Load mode: the run's largest ``|tension|`` or the prismatic force limit; fos: ``""``.
    title : str
        The quantity and its unit, e.g. ``axial load (N)``.
    note : str
        The scale in words, e.g. ``full colour at 0.84 N, this run's largest |tension|``.
    """

    mode: str
    scale: float
    basis: str
    title: str
    note: str

    @property
    def range(self) -> tuple:
        """Least and greatest value of the bar (N, or the factor of safety)."""
        return (-self.scale, self.scale) if self.mode == "load" else FOS_RANGE

    def color(self, value: float) -> tuple:
        """RGB 0..255 of a boom at ``value`` (N of tension, or a factor of safety)."""
        return load_color(value, self.scale) if self.mode == "load" else fos_color(value)

    def stops(self, n: int = 17) -> list:
        """``n`` evenly spaced ``(value, hex colour)`` pairs from the bar's least to its
        greatest value (a gradient)."""
        lo, hi = self.range
        return [(float(v), hex_color(self.color(float(v)))) for v in np.linspace(lo, hi, n)]

    def ticks(self) -> list:
        """``(value, text)`` of the bar's labelled values, least first."""
        lo, hi = self.range
        if self.mode == "load":
            return [(lo, _g(lo)), (0.0, "0"), (hi, f"+{_g(hi)}")]
        return [(1.0, "1 or less"), (2.0, "2"), (3.0, "3"), (4.0, "4 or more")]

    def as_dict(self) -> dict:
        """The bar as data (the HTML page's): mode, scale (``None`` in fos mode), basis,
        title, note, range, stops and ticks."""
        return {"mode": self.mode, "scale": self.scale if self.mode == "load" else None,
                "basis": self.basis, "title": self.title, "note": self.note,
                "range": list(self.range), "stops": self.stops(),
                "ticks": [list(t) for t in self.ticks()]}


#: The title of a load colour bar.
LOAD_TITLE = "axial load (N): tension +, compression -"


def color_scale(scene, mode: str = "load", basis: str = "run") -> ColorScale:
    """The colour scale of a scene's booms.

    Parameters
    ----------
    scene : reachbot.replay.scene.Scene
        The whole run (before any decimation: its largest load is the run's).
    mode : {"load", "fos"}
    basis : {"run", "limit"}
        Of the load: full colour at the run's largest ``|tension|`` (:func:`run_load`; the
        force limit where the run logs no load or none above zero) or at the prismatic force
        limit (:attr:`~reachbot.replay.scene.Scene.force_limit`).
    """
    if mode == "fos":
        return ColorScale("fos", math.nan, "", "factor of safety (no unit)",
                          "red at 1 or less, yellow at 2, green at 4 or more")
    if basis not in LOAD_SCALES:
        raise ValueError(f"load scale must be one of {LOAD_SCALES} (got {basis!r})")
    limit = scene.force_limit
    peak = run_load(scene)
    if basis == "run" and math.isfinite(peak) and peak > 0:
        return ColorScale("load", peak, "run", LOAD_TITLE,
                          f"full colour at {_g(peak)} N, this run's largest |tension|")
    why = "" if basis == "limit" else (
        " (a plan: no loads)" if scene.kind == "plan" else " (no load logged)"
        if not math.isfinite(peak) else " (no load in this run)")
    return ColorScale("load", limit, "limit", LOAD_TITLE,
                      f"full colour at {_g(limit)} N, the force limit{why}")


def boom_identity_colors(n: int) -> tuple:
    """Hex colours of booms ``0 .. n - 1``, as the figures draw them."""
    return boom_colors(n)


def hex_rgb(text: str) -> tuple:
    """RGB 0..255 of a ``#rrggbb`` colour."""
    return tuple(int(text[j:j + 2], 16) for j in (1, 3, 5))


def hex_color(rgb) -> str:
    return "#%02x%02x%02x" % tuple(int(v) for v in rgb)
