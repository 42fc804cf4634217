"""Structural model of a rollable boom: cross-section properties and factor of safety.

The booms of ReachBot are rollable thin-walled shells (paper Section 3B): a *slit tube* (an open
circular arc, e.g. a steel tape measure, a "tape spring") or a *TRAC* boom (Triangular Rollable
And Collapsible: two tape-spring flanges bonded back to back along a flat web). Rolled on a
spool they are flat; extended, the curved section gives them bending and buckling stiffness.

Cross-section (:class:`BoomSection`, plain Python, computed once)
-----------------------------------------------------------------
Every shell is an exact annular sector (mid-surface radius ``R``, wall thickness ``t``,
subtended angle ``alpha``), so area, centroid and the second-moment tensor are closed forms for
any ``t/R`` (:func:`annular_sector_moments`); the TRAC web is a rectangle of two bonded layers.
The principal centroidal second moments are ``I_min <= I_max``; the section moduli are
``S = I / c`` with ``c`` the largest distance of the section from the principal axis. For a thin
arc (``t << R``, half-angle ``beta = alpha / 2``) these reduce to the textbook values (Roark's
*Formulas for Stress and Strain*, thin circular arc; see :func:`thin_arc_properties`)::

    A = 2 beta R t,   x_c = R sin(beta) / beta   (centroid from the arc centre),
    I_sym  = R^3 t (beta - sin beta cos beta)                  (about the symmetry axis),
    I_perp = R^3 t (beta + sin beta cos beta - 2 sin^2 beta / beta)   (centroidal, normal to it).

For the tape-measure default (``beta = pi / 3``) ``I_perp`` is the minimum: the curved section is
weakest bending "across its depth" (the mode in which a tape measure folds).

Failure modes of one boom (compiled, :func:`boom_fos`)
------------------------------------------------------
A boom of length ``L`` carries the axial force ``N`` (the tension ``u . x``, positive pulling)
and the lateral tip load ``V = u_perp . x`` (the revolute torque over the length,
``V = tau_theta / L``). The gripper is a pin (no moment at the tip) and the shoulder pivot
balances the lateral load with the torque ``tau_theta``, so the bending moment grows linearly
from zero at the tip to ``M = |V| L = |tau_theta|`` at the shoulder.

Each mode gives a *load factor*: the factor by which the present loads ``(N, V)`` can be scaled
before the boom fails. The factor of safety of the boom is the least of them, that of the robot
the least over its anchored booms (:func:`robot_fos`).

1. Euler buckling (compression ``P = -N > 0``): ``P_cr = pi^2 E I_min / (K L)^2`` with
   ``K = 1`` by default: pinned-pinned, because the tip is a pin joint and the shoulder pivot is a
   torque-controlled revolute joint that offers no rotational stiffness against buckling.
   Factor ``P_cr / P``; infinite in tension.
2. Axial yield: ``sigma_y A / |N|`` (in tension or compression).
3. Combined axial load and bending (a beam-column, only when ``M > 0``): the largest fibre stress
   ``|N| / A + M_amp / S_min = sigma_y`` with ``S_min`` the smaller section modulus (the planar
   model does not fix how the section is oriented in the plane, so the weak axis is assumed).
   Tension is given no credit (``M_amp = M``: its straightening effect on the deflection is
   ignored, and its stress adds to the bending stress on the tensile fibre); compression amplifies
   the moment, ``M_amp = M / (1 - P / P_cr)``. This amplification bounds the exact one of a
   pinned column under an end moment, ``1 / sin(pi sqrt(P / P_cr))`` beyond ``P_cr / 4`` and 1
   below (tested in ``tests/model/test_structure.py``). Scaling both loads by ``lambda`` and
   solving for the stress limit gives the smaller root of
   ``a p lambda^2 - (a + m + sigma_y p) lambda + sigma_y = 0`` (``a = |N| / A``, ``m = M / S``,
   ``p = P / P_cr``), evaluated in the cancellation-free form
   ``lambda = 2 sigma_y / (B + sqrt(B^2 - 4 a p sigma_y))``. It never exceeds the factors of
   modes 1 and 2, and tends to the smaller of them as ``M -> 0``.

Not modelled: local fold (snap-through) and flexural-torsional buckling of the open section,
shell imperfections, and fatigue; they lower the real limits. Use :attr:`BoomSection.buckling_knockdown`
for an imperfection knock-down on ``P_cr`` if needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from reachbot._jit import jit
from reachbot.scenario.limits import BOOM_ANGLE_MIN, BOOM_MIN_THICKNESS_RATIO

#: Failure-mode codes returned by :func:`boom_fos` and :func:`robot_fos`.
MODE_NONE = 0
MODE_BUCKLING = 1
MODE_YIELD = 2
MODE_COMBINED = 3
MODE_NAMES = ("none", "buckling", "axial yield", "combined axial + bending")
#: Relative margin by which the combined mode must undercut the axial modes to be named.
COMBINED_MARGIN = 1e-6


# --- cross-section geometry (Python, exact closed forms) --------------------------------------------
def annular_sector_moments(cx, cy, r_in, r_out, phi0, phi1):
    """Exact area moments of an annular sector, about the origin of its coordinates.

    The sector is ``{(cx, cy) + rho (cos phi, sin phi): r_in <= rho <= r_out,
    phi0 <= phi <= phi1}``.

    Returns
    -------
    numpy.ndarray, shape (6,)
        ``(A, int x dA, int y dA, int x^2 dA, int y^2 dA, int x y dA)`` in m^2, m^3, m^3, m^4,
        m^4, m^4.
    """
    dphi = phi1 - phi0
    k2 = (r_out ** 2 - r_in ** 2) / 2.0
    k3 = (r_out ** 3 - r_in ** 3) / 3.0
    k4 = (r_out ** 4 - r_in ** 4) / 4.0
    area = k2 * dphi
    qc = k3 * (math.sin(phi1) - math.sin(phi0))          # int rho cos
    qs = k3 * (math.cos(phi0) - math.cos(phi1))          # int rho sin
    s2 = (math.sin(2.0 * phi1) - math.sin(2.0 * phi0)) / 4.0
    cc = k4 * (dphi / 2.0 + s2)                          # int rho^2 cos^2
    ss = k4 * (dphi / 2.0 - s2)                          # int rho^2 sin^2
    sc = k4 * (math.cos(2.0 * phi0) - math.cos(2.0 * phi1)) / 4.0
    return np.array([
        area,
        cx * area + qc,
        cy * area + qs,
        cx * cx * area + 2.0 * cx * qc + cc,
        cy * cy * area + 2.0 * cy * qs + ss,
        cx * cy * area + cx * qs + cy * qc + sc,
    ])


def rectangle_moments(x0, x1, y0, y1):
    """Exact area moments of the rectangle ``[x0, x1] x [y0, y1]`` (same layout as
    :func:`annular_sector_moments`)."""
    w, h = x1 - x0, y1 - y0
    area = w * h
    return np.array([
        area,
        area * (x0 + x1) / 2.0,
        area * (y0 + y1) / 2.0,
        h * (x1 ** 3 - x0 ** 3) / 3.0,
        w * (y1 ** 3 - y0 ** 3) / 3.0,
        (x1 ** 2 - x0 ** 2) * (y1 ** 2 - y0 ** 2) / 4.0,
    ])


def _angle_in(phi, phi0, phi1):
    """Whether the direction ``phi`` lies in the angular range ``[phi0, phi1]`` (mod 2 pi)."""
    return (phi - phi0) % (2.0 * math.pi) <= (phi1 - phi0) + 1e-15


def _sector_extent(cx, cy, r_in, r_out, phi0, phi1, dx, dy):
    """Smallest and largest value of ``d . p`` over the sector's points ``p``."""
    vals = []
    for rho in (r_in, r_out):
        for phi in (phi0, phi1):
            vals.append(dx * (cx + rho * math.cos(phi)) + dy * (cy + rho * math.sin(phi)))
    psi = math.atan2(dy, dx)
    base = dx * cx + dy * cy
    if _angle_in(psi, phi0, phi1):
        vals.append(base + r_out)
    if _angle_in(psi + math.pi, phi0, phi1):
        vals.append(base - r_out)
    return min(vals), max(vals)


@dataclass(frozen=True)
class BoomSection:
    """Cross-section and material of a rollable boom.

    Attributes
    ----------
    kind : {"slit_tube", "trac"}
        ``"slit_tube"``: one open circular arc (tape spring, steel tape measure). ``"trac"``: two
        such arcs (flanges) bonded back to back along a flat web of height ``web``, curling away
        from each other (Triangular Rollable And Collapsible boom).
    radius : float
        Mid-surface radius of the arc(s), m.
    thickness : float
        Wall thickness of the arc(s), m (the TRAC web is two layers, ``2 t`` thick).
    angle : float
        Angle subtended by each arc, rad, in ``(0, 2 pi)``.
    web : float
        TRAC web height, m (ignored for a slit tube).
    youngs_modulus : float
        Young's modulus ``E``, Pa.
    yield_strength : float
        Yield strength ``sigma_y``, Pa (the same in tension and compression).
    k_factor : float
        Effective-length factor ``K`` of Euler buckling (1: pinned-pinned, see the module notes).
    buckling_knockdown : float
        Factor in ``(0, 1]`` applied to the Euler load for imperfections and local modes not
        modelled (1: the ideal column).

    Defaults: a 1-inch steel tape-measure blade, the kind of rollable boom of the paper's
    prototype (Section 6A: "constrained by the size of the rollable booms"). A 25 mm (1 in) blade
    of about 0.15 mm carbon spring steel, curved to a transverse radius of about 12.7 mm (0.5 in):
    with ``alpha = 2 pi / 3`` the arc length ``R alpha = 26.6 mm`` matches the blade width. ``E =
    200 GPa`` is that of carbon steel; ``sigma_y = 1 GPa`` is a conservative yield strength for
    hardened and tempered spring steel (AISI 1075/1095 class: about 1 to 1.5 GPa). These are
    representative assumptions, not measured prototype data.
    """

    kind: Literal["slit_tube", "trac"] = "slit_tube"
    radius: float = 12.7e-3
    thickness: float = 0.15e-3
    angle: float = 2.0 * math.pi / 3.0
    web: float = 0.0
    youngs_modulus: float = 200e9
    yield_strength: float = 1.0e9
    k_factor: float = 1.0
    buckling_knockdown: float = 1.0
    _props: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.kind not in ("slit_tube", "trac"):
            raise ValueError(f"kind must be 'slit_tube' or 'trac', got {self.kind!r}")
        for name in ("radius", "thickness", "youngs_modulus", "yield_strength", "k_factor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        if not 0.0 < self.angle < 2.0 * math.pi:
            raise ValueError(f"angle must be in (0, 2 pi) rad, got {self.angle!r}")
        if not 0.5 * self.thickness < self.radius:
            raise ValueError("thickness must be less than twice the radius")
        if self.thickness < BOOM_MIN_THICKNESS_RATIO * self.radius:
            raise ValueError(f"thickness must be at least {BOOM_MIN_THICKNESS_RATIO:g} times the "
                             f"radius (got {self.thickness / self.radius:.3g} times): thinner "
                             "walls lose the section's second moments to rounding")
        if self.angle < BOOM_ANGLE_MIN:
            raise ValueError(f"angle must be at least {BOOM_ANGLE_MIN:g} rad (got {self.angle!r}): "
                             "narrower arcs lose the section's second moments to rounding")
        if not 0.0 < self.buckling_knockdown <= 1.0:
            raise ValueError("buckling_knockdown must be in (0, 1]")
        if not (math.isfinite(self.web) and self.web >= 0.0):
            raise ValueError("web must be a non-negative finite number")
        if self.kind == "trac" and self.web <= 0.0:
            raise ValueError("a TRAC section needs a positive web height")
        try:
            props = self._compute()
        except ArithmeticError as exc:
            raise ValueError(f"the section's properties cannot be computed ({exc})") from None
        if not all(math.isfinite(props[k]) and props[k] > 0.0
                   for k in ("area", "i_min", "i_max", "c_min", "c_max")):
            raise ValueError("the section's area and second moments come out non-positive or "
                             "not finite: radius, thickness and angle are out of range")
        object.__setattr__(self, "_props", props)

    @classmethod
    def tape_measure(cls, **changes) -> "BoomSection":
        """The default steel tape-measure slit tube (see the class notes), with ``changes``."""
        return cls(**changes)

    @classmethod
    def trac(cls, radius=12.7e-3, thickness=0.15e-3, angle=math.pi / 2.0, web=6.0e-3,
             **changes) -> "BoomSection":
        """A steel TRAC boom: two quarter-circle flanges of the tape's radius and thickness on a
        6 mm web (proportions of the TRAC booms of Murphey and Banik; an illustrative example)."""
        return cls(kind="trac", radius=radius, thickness=thickness, angle=angle, web=web,
                   **changes)

    # -- geometry ----------------------------------------------------------------------------
    def parts(self) -> list[tuple]:
        """The section as primitive parts: ``("sector", cx, cy, r_in, r_out, phi0, phi1)`` and
        ``("rect", x0, x1, y0, y1)``, m and rad, in the section frame.

        Slit tube: the arc centre is the origin and the arc is symmetric about +x. TRAC: the web
        lies on ``-web <= x <= 0`` (two layers, ``|y| <= t``), and the flanges leave its root
        (the origin) tangent to +x, curling towards +y and -y.
        """
        R, t, a = self.radius, self.thickness, self.angle
        ri, ro = R - 0.5 * t, R + 0.5 * t
        if self.kind == "slit_tube":
            return [("sector", 0.0, 0.0, ri, ro, -0.5 * a, 0.5 * a)]
        c = 0.5 * t + R
        return [("rect", -self.web, 0.0, -t, t),
                ("sector", 0.0, c, ri, ro, -0.5 * math.pi, -0.5 * math.pi + a),
                ("sector", 0.0, -c, ri, ro, 0.5 * math.pi - a, 0.5 * math.pi)]

    def _compute(self) -> dict:
        mom = np.zeros(6)
        for p in self.parts():
            mom += annular_sector_moments(*p[1:]) if p[0] == "sector" else rectangle_moments(*p[1:])
        mom = [float(v) for v in mom]
        area = mom[0]
        xc, yc = mom[1] / area, mom[2] / area
        ixx = mom[4] - area * yc * yc      # about the centroidal x axis: int (y - yc)^2
        iyy = mom[3] - area * xc * xc      # about the centroidal y axis: int (x - xc)^2
        ixy = mom[5] - area * xc * yc
        # M = int p p^T about the centroid; the second moment about an axis with unit normal n
        # is n^T M n, so the principal moments are M's eigenvalues and the distance of a point
        # from the weak axis is its projection on the eigenvector of the smallest one.
        vals, vecs = np.linalg.eigh(np.array([[iyy, ixy], [ixy, ixx]]))
        i_min, i_max = float(vals[0]), float(vals[1])
        normals = (vecs[:, 0], vecs[:, 1])
        reach = []
        for nx, ny in normals:
            lo, hi = math.inf, -math.inf
            for p in self.parts():
                if p[0] == "sector":
                    a, b = _sector_extent(p[1] - xc, p[2] - yc, *p[3:], nx, ny)
                else:
                    v = [nx * (x - xc) + ny * (y - yc) for x in p[1:3] for y in p[3:5]]
                    a, b = min(v), max(v)
                lo, hi = min(lo, a), max(hi, b)
            reach.append(float(max(-lo, hi)))
        axes = tuple((float(-n[1]), float(n[0])) for n in normals)
        return {"area": area, "centroid": (xc, yc), "ixx": ixx, "iyy": iyy, "ixy": ixy,
                "i_min": i_min, "i_max": i_max, "axis_min": axes[0], "axis_max": axes[1],
                "c_min": reach[0], "c_max": reach[1]}

    @property
    def area(self) -> float:
        """Cross-section area ``A``, m^2."""
        return self._props["area"]

    @property
    def centroid(self) -> tuple[float, float]:
        """Centroid in the section frame (see :meth:`parts`), m."""
        return self._props["centroid"]

    @property
    def centroid_offset(self) -> float:
        """Distance of the centroid from the arc centre (slit tube) or from the web root where
        the flanges meet (TRAC), m. Thin slit tube: ``R sin(beta) / beta``."""
        return math.hypot(*self._props["centroid"])

    @property
    def second_moments(self) -> tuple[float, float, float]:
        """``(I_xx, I_yy, I_xy)`` about centroidal axes parallel to the section frame, m^4."""
        p = self._props
        return p["ixx"], p["iyy"], p["ixy"]

    @property
    def i_min(self) -> float:
        """Least principal centroidal second moment of area, m^4 (buckling and weak bending)."""
        return self._props["i_min"]

    @property
    def i_max(self) -> float:
        """Greatest principal centroidal second moment of area, m^4."""
        return self._props["i_max"]

    @property
    def weak_axis(self) -> tuple[float, float]:
        """Unit direction (section frame) of the principal axis about which ``I_min`` acts."""
        return self._props["axis_min"]

    @property
    def envelope_radius(self) -> float:
        """Radius of the least circle about the centroid that holds the whole section, m.

        The boom's line (shoulder to grip) runs through the centroid, so two booms touch when
        their lines come closer than the sum of their envelope radii
        (:mod:`reachbot.model.clearance`). The farthest point of an annular sector from the
        centroid is one of its four corners or the outer arc's point straight away from the
        centroid (when that direction lies in the sector); of a rectangle, a corner.
        """
        xc, yc = self._props["centroid"]
        far = 0.0
        for part in self.parts():
            if part[0] == "rect":
                x0, x1, y0, y1 = part[1:]
                far = max(far, *(math.hypot(x - xc, y - yc) for x in (x0, x1) for y in (y0, y1)))
                continue
            cx, cy, r_in, r_out, phi0, phi1 = part[1:]
            for rho in (r_in, r_out):
                for phi in (phi0, phi1):
                    far = max(far, math.hypot(cx + rho * math.cos(phi) - xc, cy + rho * math.sin(phi) - yc))
            gap = math.hypot(cx - xc, cy - yc)
            if gap == 0.0 or _angle_in(math.atan2(cy - yc, cx - xc), phi0, phi1):
                far = max(far, gap + r_out)
        return far

    @property
    def extreme_fibre(self) -> tuple[float, float]:
        """Largest distance of the section from its weak and its strong principal axis, m."""
        return self._props["c_min"], self._props["c_max"]

    @property
    def section_modulus_weak(self) -> float:
        """``I_min / c`` for bending about the weak principal axis, m^3."""
        return self.i_min / self._props["c_min"]

    @property
    def section_modulus_strong(self) -> float:
        """``I_max / c`` for bending about the strong principal axis, m^3."""
        return self.i_max / self._props["c_max"]

    @property
    def section_modulus(self) -> float:
        """The smaller elastic section modulus ``S_min``, m^3 (used by the bending check)."""
        return min(self.section_modulus_weak, self.section_modulus_strong)

    @property
    def bending_stiffness(self) -> float:
        """``E I_min``, N m^2."""
        return self.youngs_modulus * self.i_min

    @property
    def yield_load(self) -> float:
        """Axial load at yield, ``sigma_y A``, N."""
        return self.yield_strength * self.area

    @property
    def yield_moment(self) -> float:
        """Bending moment at first yield, ``sigma_y S_min``, N m."""
        return self.yield_strength * self.section_modulus

    def euler_load(self, length) -> float | np.ndarray:
        """Euler buckling load at a boom length (m) including the knock-down, N."""
        return self.buckling_knockdown * euler_load(self.bending_stiffness, self.k_factor,
                                                    np.asarray(length, float))

    def fos_args(self) -> tuple[float, float, float, float, float, float]:
        """``(area, ei, s_min, sigma_y, k_factor, knockdown)``: the section arguments of
        :func:`boom_fos` and :func:`robot_fos`, in SI units."""
        return (self.area, self.bending_stiffness, self.section_modulus, self.yield_strength,
                self.k_factor, self.buckling_knockdown)

    def summary(self) -> dict:
        """Plain-data summary (SI units) for reports and JSON."""
        return {"kind": self.kind, "radius": self.radius, "thickness": self.thickness,
                "angle": self.angle, "web": self.web, "youngs_modulus": self.youngs_modulus,
                "yield_strength": self.yield_strength, "k_factor": self.k_factor,
                "buckling_knockdown": self.buckling_knockdown, "area": self.area,
                "centroid_offset": self.centroid_offset, "i_min": self.i_min,
                "i_max": self.i_max, "section_modulus": self.section_modulus,
                "yield_load": self.yield_load, "yield_moment": self.yield_moment}


def thin_arc_properties(radius, thickness, angle):
    """Textbook thin-walled circular-arc properties (Roark, thin circular arc; ``t << R``).

    Parameters
    ----------
    radius, thickness : float
        Mid-surface radius and wall thickness, m.
    angle : float
        Subtended angle ``alpha = 2 beta``, rad.

    Returns
    -------
    dict
        ``area`` (m^2), ``centroid`` (distance from the arc centre, m), ``i_sym`` (about the
        symmetry axis, m^4) and ``i_perp`` (centroidal, perpendicular to it, m^4).
    """
    R, t, b = radius, thickness, 0.5 * angle
    sb, cb = math.sin(b), math.cos(b)
    return {"area": 2.0 * b * R * t, "centroid": R * sb / b,
            "i_sym": R ** 3 * t * (b - sb * cb),
            "i_perp": R ** 3 * t * (b + sb * cb - 2.0 * sb * sb / b)}


# --- compiled failure modes -------------------------------------------------------------------------
@jit
def euler_load(ei, k_factor, length):
    """Euler critical load ``pi^2 E I / (K L)^2``, N.

    Parameters
    ----------
    ei : float
        Bending stiffness ``E I_min``, N m^2.
    k_factor : float
        Effective-length factor ``K``.
    length : float
        Boom length ``L``, m.
    """
    kl = k_factor * length
    return math.pi * math.pi * ei / (kl * kl)


@jit
def boom_load_factors(length, tension, lateral, area, ei, s_min, sigma_y, k_factor, knockdown):
    """Load factors of the three failure modes of one boom (see the module notes).

    Parameters
    ----------
    length : float
        Boom length ``L``, m (> 0).
    tension : float
        Axial force ``N = u . x``, N, positive in tension.
    lateral : float
        Lateral tip load ``V = u_perp . x = tau_theta / L``, N (sign irrelevant).
    area, ei, s_min, sigma_y, k_factor, knockdown : float
        Section arguments, :meth:`BoomSection.fos_args`: ``A`` (m^2), ``E I_min`` (N m^2),
        ``S_min`` (m^3), ``sigma_y`` (Pa), ``K`` and the buckling knock-down.

    Returns
    -------
    (float, float, float)
        Buckling, axial-yield and combined-bending factors; ``inf`` where a mode is not loaded.
    """
    inf = math.inf
    p = -tension if tension < 0.0 else 0.0
    m = abs(lateral) * length
    p_cr = knockdown * euler_load(ei, k_factor, length)
    lam_b = p_cr / p if p > 0.0 else inf
    a = abs(tension) / area
    lam_y = sigma_y / a if a > 0.0 else inf
    if m > 0.0:
        ms = m / s_min
        pr = p / p_cr
        bb = a + ms + sigma_y * pr
        disc = bb * bb - 4.0 * a * pr * sigma_y
        if disc < 0.0:
            disc = 0.0
        lam_c = 2.0 * sigma_y / (bb + math.sqrt(disc))
    else:
        lam_c = inf
    return lam_b, lam_y, lam_c


@jit
def boom_fos(length, tension, lateral, area, ei, s_min, sigma_y, k_factor, knockdown):
    """Factor of safety of one boom and the mode that sets it.

    Arguments as in :func:`boom_load_factors`.

    Returns
    -------
    (float, int)
        ``(fos, mode)``: the least load factor (``inf`` for an unloaded boom) and its
        ``MODE_*`` code. The combined mode is never above the other two; it is named only where
        bending lowers the factor by more than :data:`COMBINED_MARGIN` (relative), so that a
        boom loaded axially up to rounding reports buckling or axial yield. On a tie between
        buckling and yield, buckling is named.
    """
    lb, ly, lc = boom_load_factors(length, tension, lateral, area, ei, s_min, sigma_y, k_factor,
                                   knockdown)
    fos = math.inf
    mode = MODE_NONE
    if lb < fos:
        fos = lb
        mode = MODE_BUCKLING
    if ly < fos:
        fos = ly
        mode = MODE_YIELD
    if lc < fos * (1.0 - COMBINED_MARGIN):
        mode = MODE_COMBINED
    if lc < fos:
        fos = lc
    return fos, mode


@jit
def robot_fos(lengths, tensions, laterals, mask, area, ei, s_min, sigma_y, k_factor, knockdown):
    """Factor of safety of the robot: the least over its anchored booms.

    Parameters
    ----------
    lengths, tensions, laterals : numpy.ndarray, shape (n_booms,)
        Per boom: length (m), axial tension (N) and lateral tip load (N).
    mask : numpy.ndarray of bool, shape (n_booms,)
        Booms that carry load (anchored).
    area, ei, s_min, sigma_y, k_factor, knockdown : float
        Section arguments, :meth:`BoomSection.fos_args`.

    Returns
    -------
    (float, int, int)
        ``(fos, mode, boom)``; ``boom`` is -1 (and ``fos`` infinite) if no boom is loaded.
    """
    fos = math.inf
    mode = MODE_NONE
    boom = -1
    for i in range(lengths.shape[0]):
        if mask[i]:
            f, md = boom_fos(lengths[i], tensions[i], laterals[i], area, ei, s_min, sigma_y,
                             k_factor, knockdown)
            if f < fos:
                fos = f
                mode = md
                boom = i
    return fos, mode, boom
