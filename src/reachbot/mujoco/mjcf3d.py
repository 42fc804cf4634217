"""The spatial (3D) ReachBot of a scenario as a MuJoCo model (MJCF).

The 3D counterpart of :mod:`reachbot.mujoco.mjcf`; :func:`reachbot.mujoco.mjcf.build_mjcf`
and :func:`~reachbot.mujoco.mjcf.load_model` hand a 3D scenario (``scenario.dimension == 3``)
to :func:`build_mjcf3` (the index of the compiled model, :class:`~reachbot.mujoco.mjcf.MjIndex`,
serves both dimensions). Conventions are those of
:mod:`reachbot.model.spatial`.

Model structure (all names are fixed, so scripts and the viewer can find things)
--------------------------------------------------------------------------------
- ``body``: the robot body on the free joint ``body``. Its frame is at the centre of mass, so
  ``qpos`` of the joint is ``(p, q)`` exactly as in our state (position in ``C_w``, the unit
  quaternion ``(w, x, y, z)`` body to world). ``qvel`` is ``(v, omega_r)``: the centre-of-mass
  velocity in ``C_w`` and the angular velocity **in the body frame** (MuJoCo's convention for
  free joints; ours is ``omega = R omega_r`` in ``C_w``). Its mass and full inertia tensor
  (``fullinertia``, body frame) are the *true* plant values: ``robot.body_mass`` times
  ``sim.mass_scale`` and ``robot.inertia`` times ``sim.inertia_scale`` (default the mass scale),
  as in :func:`reachbot.simulation.model.parameter_vector`. A box geom of ``body_size``.
- Per boom i, three bodies in a chain, at the shoulder ``s_i`` with the shoulder axes ``A_i``:
  ``boom{i}`` on the hinge ``az{i}`` about the shoulder z axis (the azimuth), ``elev{i}`` on the
  hinge ``el{i}`` about the rotated frame's ``-y`` axis (the elevation, positive towards the
  shoulder's +z), and ``ee{i}`` on the slide ``b{i}`` along the boom axis (the length). ``qpos``
  of ``az{i}, el{i}, b{i}`` is ``q_i = (alpha_i, beta_i, b_i)`` of our model and their
  ``qvel`` its rates, so the motors' generalized forces are our efforts. ``ee{i}`` is the
  end-effector: a point-ish mass (``robot.end_effector_mass``, the tiny explicit inertia
  ``ee_inertia``, default :data:`reachbot.mujoco.mjcf.EE_INERTIA` ``[3]``) with the tip site ``tip{i}`` at its origin;
  ``boom{i}`` carries the site ``shoulder{i}``.
- Booms are massless in our model. MuJoCo rejects moving bodies without mass and inertia, so
  ``boom{i}`` and ``elev{i}`` each carry ``boom_mass`` (default 1e-6 kg, as in the planar model)
  at the shoulder with radius of gyration :data:`reachbot.mujoco.mjcf.BOOM_GYRATION`. Neither
  link has a degree of freedom of its own (each sits at the shoulder on a hinge that also
  carries the end-effector), so the small value does not make the mass matrix ill-conditioned;
  the residual it leaves is linear in it (see :mod:`reachbot.mujoco.validate`).
- The XML places every body at the start stance and gives each hinge and slide that start value
  as its ``ref``, so ``qpos0`` is the start stance, with every tip exactly on its anchor (joints
  from :func:`reachbot.model.spatial.boom_triad`); the keyframe ``start`` holds the same state.
- Actuators ``torque_az{i}``, ``torque_el{i}`` and ``force{i}`` (actuators ``3 i, 3 i + 1,
  3 i + 2``): motors with gear 1 on ``az{i}``, ``el{i}``, ``b{i}``, so ``data.ctrl.reshape(n, 3)``
  is our efforts array ``(tau_alpha, tau_beta, f_b)``; ``ctrlrange`` is plus or minus the boom's
  ``effort`` limits.
- World: a site ``anchor{j}`` per anchor; per anchoring the traversal uses (boom i on anchor j:
  the start grasp and every end-effector waypoint, :func:`used_grips`) a grip site
  ``grip{i}_{j}`` (initially on the anchor) and a site-based ``connect`` equality ``grip{i}_{j}``
  from ``tip{i}`` to it, active in the start grasp only. The grip site is where the gripper
  holds: the simulator moves it to wherever the tip is when the gripper closes, as our plant
  does. The gripper is a ball joint (the connect constrains the tip's position only).
- The terrain: the mesh asset ``terrain`` written into the MJCF itself (its ``vertex`` and
  ``face`` data inline, so the file is self-contained; MuJoCo stores the vertices in single
  precision, within 1e-7 m of ours) and the geom ``terrain``, visual only
  (``contype = conaffinity = 0``, half transparent; MuJoCo re-centres a mesh on its own frame
  and sets the geom's pose to keep it in place). The mesh asset has ``inertia="shell"``, so an
  open surface (a tube without caps) compiles too; a static geom has no mass anyway. The plant
  leaves it out (``terrain=False``): it changes nothing in the dynamics.
- Spatial tendons ``boom{i}`` from ``shoulder{i}`` to ``tip{i}`` only draw the booms (no force);
  the plant leaves them out (``visual_booms=False``).

Physics options: gravity ``world.gravity``, no contacts, the scenario's step, RK4 (or MuJoCo's
semi-implicit Euler for ``sim.integrator = "euler"``), the Newton solver with a tight tolerance,
and the planar model's stiff equality constraints (``solref`` = 5 steps, damping ratio 1;
``solimp`` 0.9999).
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from reachbot.mujoco.mjcf import (
    ANCHOR_RADIUS, BOOM_GYRATION, BOOM_MASS, BOOM_RGBA, CONSTRAINT_STEPS, EE_INERTIA, EE_RADIUS,
    ITERATIONS, SOLIMP, TOLERANCE, _f, _v, plant_masses, start_joints, start_qpos,
)

TERRAIN_RGBA = "0.62 0.58 0.52 0.35"


def used_grips(scenario) -> list[tuple[int, int]]:
    """``(boom, anchor)`` of every anchoring the traversal uses: the start grasp and each
    end-effector waypoint's, sorted."""
    pairs = {(i, int(a)) for i, a in enumerate(scenario.start.grasp)}
    for wp in scenario.waypoint:
        if wp.boom is not None:
            pairs.add((int(wp.boom), int(wp.anchor)))
    return sorted(pairs)


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _r_elevation(b: float) -> np.ndarray:
    """Rotation by ``b`` about ``-y``: takes x towards +z."""
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _quat(R) -> str:
    from reachbot.model.rotations import matrix_to_quat

    return _v(*matrix_to_quat(R))


def _mesh_numbers(values, fmt: str) -> str:
    return " ".join(fmt % v for v in np.asarray(values).ravel())


def build_mjcf3(scenario, boom_mass: float = BOOM_MASS, *, ee_inertia: float = EE_INERTIA[3],
                constraint_steps: float = CONSTRAINT_STEPS, solimp=SOLIMP,
                tolerance: float = TOLERANCE, iterations: int = ITERATIONS,
                visual_booms: bool = True, terrain: bool = True) -> str:
    """The MJCF text of a 3D scenario's robot, terrain and anchors (see the module docstring).

    Parameters
    ----------
    scenario : reachbot.scenario.spatial.Scenario3D
    boom_mass : float
        Mass of each of the two links of a boom, kg (> 0).
    ee_inertia : float
        Moment of inertia of each end-effector about its centre, kg m^2 (> 0).
    constraint_steps : float
        Time constant of the grip constraints in steps of ``sim.dt`` (``solref``).
    solimp : sequence of 5 floats
        MuJoCo ``solimp`` of those constraints.
    tolerance : float
        Constraint solver tolerance.
    iterations : int
        Constraint solver iteration cap.
    visual_booms : bool
        Draw the booms as tendons (for the viewer; no effect on the dynamics).
    terrain : bool
        Include the terrain mesh (visual only; no effect on the dynamics).

    Returns
    -------
    str
        The XML text; ``mujoco.MjModel.from_xml_string`` compiles it.
    """
    if not boom_mass > 0.0 or not ee_inertia > 0.0:
        raise ValueError("boom_mass and ee_inertia must be positive")
    from reachbot.simulation.model import robot_arrays

    r, sim, world = scenario.robot, scenario.sim, scenario.world
    arr = robot_arrays(r)
    n = len(arr["shoulders"])
    anchors = np.asarray(world.anchors, float)
    p0 = np.asarray(scenario.start.body, float)
    q0 = np.asarray(scenario.start.attitude, float)
    q0 = q0 / np.linalg.norm(q0)
    joints = start_joints(scenario)
    mass, inertia = plant_masses(scenario)
    dt = sim.dt
    integrator = {"rk4": "RK4", "euler": "Euler"}[sim.integrator]
    solref = f"{_f(constraint_steps * dt)} 1"
    imp = _v(*solimp)
    grasp = list(scenario.start.grasp)
    pairs = used_grips(scenario)
    surface = world.surface()

    lo = np.minimum(anchors.min(axis=0), p0)
    hi = np.maximum(anchors.max(axis=0), p0)
    center = 0.5 * (lo + hi)
    extent = max(float(np.max(hi - lo)), 1.0)

    out = []
    w = out.append
    w(f'<mujoco model={quoteattr("reachbot-" + scenario.name)}>')
    w(f"  <!-- spatial ReachBot of scenario {scenario.name!r}, written by reachbot "
      "(see reachbot.mujoco.mjcf3d). Units SI, angles rad, quaternions (w, x, y, z). -->")
    w('  <compiler angle="radian" autolimits="true"/>')
    w(f'  <option timestep="{_f(dt)}" gravity="{_v(*world.gravity)}" integrator="{integrator}" '
      f'solver="Newton" iterations="{int(iterations)}" tolerance="{_f(tolerance)}">')
    w('    <flag contact="disable"/>')
    w("  </option>")
    w(f'  <statistic center="{_v(*center)}" extent="{_f(extent)}"/>')
    w('  <visual><global azimuth="-120" elevation="-20" offwidth="1600" offheight="1200"/>'
      "</visual>")
    w("  <default>")
    w('    <geom contype="0" conaffinity="0"/>')
    w(f'    <equality solref="{solref}" solimp="{imp}"/>')
    w("  </default>")
    if terrain:
        w("  <asset>")
        w(f'    <mesh name="terrain" inertia="shell" '
          f'vertex="{_mesh_numbers(surface.vertices, "%.9g")}" '
          f'face="{_mesh_numbers(surface.faces, "%d")}"/>')
        w("  </asset>")
    w("  <worldbody>")
    w(f'    <light name="top" pos="{_v(center[0], center[1], center[2] + extent)}" '
      'dir="0 0 -1" directional="true"/>')
    if terrain:
        w(f'    <geom name="terrain" type="mesh" mesh="terrain" contype="0" conaffinity="0" '
          f'group="1" rgba="{TERRAIN_RGBA}"/>')
    for j, a in enumerate(anchors):
        w(f'    <site name="anchor{j}" pos="{_v(*a)}" size="{_f(ANCHOR_RADIUS)}" '
          'rgba="0.95 0.95 0.95 1"/>')
    for i, j in pairs:
        w(f'    <site name="grip{i}_{j}" pos="{_v(*anchors[j])}" size="0.01" group="5"/>')
    w(f'    <body name="body" pos="{_v(*p0)}" quat="{_v(*q0)}">')
    w('      <freejoint name="body"/>')
    I = inertia
    w(f'      <inertial pos="0 0 0" mass="{_f(mass)}" '
      f'fullinertia="{_v(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])}"/>')
    w(f'      <geom name="body" type="box" size="{_v(*(0.5 * np.asarray(r.body_size)))}" '
      'rgba="0.96 0.86 0.54 1"/>')
    bi = boom_mass * BOOM_GYRATION ** 2
    for i in range(n):
        al, be, b = joints[i]
        rgba = BOOM_RGBA[i % len(BOOM_RGBA)]
        frame = arr["axes"][i] @ _rz(al)
        w(f'      <body name="boom{i}" pos="{_v(*arr["shoulders"][i])}" quat="{_quat(frame)}">')
        w(f'        <joint name="az{i}" type="hinge" axis="0 0 1" ref="{_f(al)}"/>')
        w(f'        <inertial pos="0 0 0" mass="{_f(boom_mass)}" diaginertia="{_v(bi, bi, bi)}"/>')
        w(f'        <site name="shoulder{i}" size="0.015"/>')
        w(f'        <body name="elev{i}" quat="{_quat(_r_elevation(be))}">')
        w(f'          <joint name="el{i}" type="hinge" axis="0 -1 0" ref="{_f(be)}"/>')
        w(f'          <inertial pos="0 0 0" mass="{_f(boom_mass)}" '
          f'diaginertia="{_v(bi, bi, bi)}"/>')
        w(f'          <body name="ee{i}" pos="{_v(b, 0.0, 0.0)}">')
        w(f'            <joint name="b{i}" type="slide" axis="1 0 0" ref="{_f(b)}"/>')
        w(f'            <inertial pos="0 0 0" mass="{_f(r.end_effector_mass)}" '
          f'diaginertia="{_v(ee_inertia, ee_inertia, ee_inertia)}"/>')
        w(f'            <geom name="ee{i}" type="sphere" size="{_f(EE_RADIUS)}" rgba="{rgba}"/>')
        w(f'            <site name="tip{i}" size="0.01"/>')
        w("          </body>")
        w("        </body>")
        w("      </body>")
    w("    </body>")
    w("  </worldbody>")
    if visual_booms:
        w("  <tendon>")
        for i in range(n):
            w(f'    <spatial name="boom{i}" width="0.012" rgba="{BOOM_RGBA[i % len(BOOM_RGBA)]}">'
              f'<site site="shoulder{i}"/><site site="tip{i}"/></spatial>')
        w("  </tendon>")
    w("  <equality>")
    for i, j in pairs:
        active = "true" if grasp[i] == j else "false"
        w(f'    <connect name="grip{i}_{j}" site1="tip{i}" site2="grip{i}_{j}" '
          f'active="{active}"/>')
    w("  </equality>")
    w("  <actuator>")
    for i in range(n):
        ta, tb, fb = arr["limits"][i]
        w(f'    <motor name="torque_az{i}" joint="az{i}" gear="1" ctrllimited="true" '
          f'ctrlrange="{_v(-ta, ta)}"/>')
        w(f'    <motor name="torque_el{i}" joint="el{i}" gear="1" ctrllimited="true" '
          f'ctrlrange="{_v(-tb, tb)}"/>')
        w(f'    <motor name="force{i}" joint="b{i}" gear="1" ctrllimited="true" '
          f'ctrlrange="{_v(-fb, fb)}"/>')
    w("  </actuator>")
    w("  <keyframe>")
    w(f'    <key name="start" qpos="{_v(*start_qpos(scenario))}"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return "\n".join(out) + "\n"
