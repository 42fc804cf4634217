"""The boom colours, one home for the figures and the replays (no matplotlib, no numpy).

Booms 0..3 take the first four Okabe-Ito colours (colour-blind safe), booms 4 and on (a robot
with ``[[robot.booms]]``) the rest of Okabe-Ito, then distinct darker and lighter shades; sixteen
colours in all, the most booms a robot has. The same boom has the same colour in both dimensions,
in every figure (:mod:`reachbot.figures`) and in every replay (:mod:`reachbot.replay`).

Colours are ``#rrggbb`` strings (matplotlib reads them; the replays convert them with
:func:`reachbot.replay.style.hex_rgb`).
"""

from __future__ import annotations

#: One colour per boom 0..3 of the default robot.
BOOM_COLORS = ("#0072b2", "#d55e00", "#009e73", "#cc79a7")
#: Colours of booms 4 and on.
MORE_BOOM_COLORS = ("#56b4e9", "#e69f00", "#000000", "#7f4f24", "#6a3d9a", "#b15928",
                    "#1b7837", "#762a83", "#8c510a", "#01665e", "#c51b7d", "#4d4d4d")
#: The whole palette, boom ``i`` drawn in ``PALETTE[i % len(PALETTE)]``.
PALETTE = BOOM_COLORS + MORE_BOOM_COLORS


def boom_color(i: int) -> str:
    """Colour of boom ``i`` (``#rrggbb``; the palette repeats past its sixteen colours)."""
    return PALETTE[i % len(PALETTE)]


def boom_colors(n: int) -> tuple:
    """Colours of booms ``0 .. n - 1``."""
    return tuple(boom_color(i) for i in range(n))
