"""Colours shared by the viewer, the HTML replay and the video (the HTML file's JavaScript
repeats :func:`load_color` and :func:`fos_color`; ``tests/replay`` checks they agree).

- **Load**: a boom in tension is blue, in compression red; the colour runs from a pale grey at
  no load to full blue / red at the prismatic force limit (a massless boom carries its efforts,
  so its axial load is bounded by the limit). An unknown load (an older run) is grey.
- **Factor of safety**: green at 4 or more, through yellow at 2, to red at 1 or less; an
  unloaded boom (infinite factor) is green.
- **Which boom**: each boom's own colour, the figures' (:func:`reachbot.palette.boom_color`,
  which imports no matplotlib), rings its gripper and marks its row in the panels.
"""

from __future__ import annotations

import math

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


def boom_color(scene, k: int, i: int, mode: str = "load") -> tuple:
    """Colour of boom ``i`` at frame ``k`` of a scene, by ``load`` or ``fos``."""
    if mode == "fos" and scene.fos_logged:
        return fos_color(float(scene.fos[k, i]))
    return load_color(float(scene.tension[k, i]), scene.force_limit)


def boom_identity_colors(n: int) -> tuple:
    """Hex colours of booms ``0 .. n - 1``, as the figures draw them."""
    return boom_colors(n)


def hex_rgb(text: str) -> tuple:
    """RGB 0..255 of a ``#rrggbb`` colour."""
    return tuple(int(text[j:j + 2], 16) for j in (1, 3, 5))


def hex_color(rgb) -> str:
    return "#%02x%02x%02x" % tuple(rgb)
