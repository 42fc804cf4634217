"""The planar ReachBot of a scenario as a MuJoCo model (MJCF).

Model structure (all names are fixed, so scripts and the viewer can find things)
--------------------------------------------------------------------------------
- ``body``: the robot body, on three joints in this order: slides ``body_x`` and ``body_y`` along
  the world axes (written in the body's start frame, so for a turned start their ``axis`` looks
  turned) and the hinge ``body_yaw`` about the world z axis. Its inertial frame is at the
  centre of mass; mass and inertia are the *true* plant values (``robot.body_mass`` times
  ``sim.mass_scale``, the inertia times ``sim.inertia_scale``), as in our own plant.
- ``boom{i}`` (i = 0..n-1, the robot's booms in their order: by default the four corners
  counter-clockwise from the front-left one, or the 3 to 16 shoulders of ``[[robot.booms]]``): a
  child of ``body`` at the shoulder ``c_i`` on the hinge ``theta{i}`` (the boom angle from the
  body x axis). It carries the
  boom's own small mass (``boom_mass``, at the shoulder, with an explicit small inertia).
- ``ee{i}``: a child of ``boom{i}`` on the slide ``b{i}`` along the boom axis (the boom length);
  the end-effector point mass (``robot.end_effector_mass``, a tiny explicit inertia) with the tip
  site ``tip{i}`` at its origin. Booms are massless in our model; here they weigh ``boom_mass``.
- Joint values are the paper's joint coordinates: ``qpos`` of ``body_x, body_y, body_yaw`` is the
  body pose ``(x, y, phi)`` in the world frame, ``qpos`` of ``theta{i}`` and ``b{i}`` is ``q_i =
  (b_i, theta_i)``. The XML places every body at the start stance and gives each joint that start
  value as its ``ref``, so ``qpos0`` (what the viewer and ``mj_resetData`` start from) is the start
  stance itself, consistent with the anchors; the keyframe ``start`` holds the same state.
- Actuators ``force{i}`` (on ``b{i}``) and ``torque{i}`` (on ``theta{i}``): motors with gear 1, so
  ``ctrl`` is ``(f_b, tau_theta)`` in N and N m; actuator ``2 i`` is the force and ``2 i + 1`` the
  torque of boom i, i.e. ``data.ctrl.reshape(n, 2)`` is our efforts array. ``ctrlrange`` is plus or
  minus the scenario's limits.
- World: a site ``anchor{j}`` per anchor, a thin box geom ``wall{k}`` per wall segment (no
  collisions anywhere: contacts are disabled), and per possible anchoring (boom i on anchor j) a
  grip site ``grip{i}_{j}`` (initially on the anchor) and a site-based ``connect`` equality
  ``grip{i}_{j}`` between ``tip{i}`` and it, active in the start grasp only. The grip site is where
  the gripper holds: the simulator moves it to wherever the tip is when the gripper closes (within
  the planner's tolerance of the anchor), as our own plant does, so that closing the gripper does
  not yank the tip across the remaining error.
- Equalities ``hold_x``, ``hold_y``, ``hold_yaw`` (joint equalities on the body's joints, inactive):
  they hold the body still during end-effector movement in the ``"frozen"`` mode (the paper's
  assumption); their ``polycoef[0]`` is set to the pose to hold when they are switched on.
- Spatial tendons ``boom{i}`` from ``shoulder{i}`` to ``tip{i}`` only draw the booms; they have no
  stiffness, damping or limit and exert no force. The simulator leaves them out
  (``visual_booms=False``): they change nothing but cost MuJoCo about a tenth of its step.

Physics options: no gravity (the plane of motion is the wall plane), no contacts, the scenario's
step, RK4 (or MuJoCo's semi-implicit Euler for ``sim.integrator = "euler"``), the Newton solver
with a tight tolerance, and stiff equality constraints (``solref``, ``solimp`` below).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

#: Default mass of each boom, kg. Our booms are massless, but MuJoCo rejects moving bodies without
#: mass and inertia. The boom mass is the main physical difference between the plants: on the
#: coupled hallway traversal the largest body difference is about 7 mm at 1e-2 kg, 1.3 mm at 1e-3,
#: 0.2 mm at 1e-4 and 0.07 mm at 1e-6 kg (see :mod:`reachbot.mujoco.validate`). The boom has no
#: degree of freedom of its own (it sits at the shoulder on the hinge that also carries the
#: end-effector), so a small value does not make the mass matrix ill-conditioned.
BOOM_MASS = 1e-6
#: Radius of gyration of a boom about its shoulder, m (sets its explicit inertia).
BOOM_GYRATION = 0.05
#: Moment of inertia of an end-effector about its own centre, kg m^2 (a point mass would be 0;
#: against ``m b^2`` of a 1 kg end-effector on a metre-long boom this is a 1e-6 effect).
EE_INERTIA = 1e-6
#: Equality-constraint impedance (MuJoCo ``solimp``): constant and close to 1, i.e. stiff.
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Constraint time constant in steps (MuJoCo ``solref[0] = CONSTRAINT_STEPS * dt``, damping ratio
#: 1); MuJoCo needs at least 2 steps for stability.
CONSTRAINT_STEPS = 5.0
#: Solver tolerance and iteration cap.
TOLERANCE = 1e-12
ITERATIONS = 50

#: Visual sizes, m.
WALL_THICKNESS = 0.05
ANCHOR_RADIUS = 0.05
EE_RADIUS = 0.04
#: Boom colours (MJCF ``rgba``), repeated past the eighth boom.
BOOM_RGBA = ("0 0.447 0.698 1", "0.835 0.369 0 1", "0 0.62 0.451 1", "0.8 0.475 0.655 1",
             "0.941 0.894 0.259 1", "0.337 0.706 0.914 1", "0.902 0.624 0 1", "0 0 0 1")


@dataclass(frozen=True)
class MjIndex:
    """Where the ReachBot quantities live in a compiled model.

    Attributes
    ----------
    body_qpos, body_dof : numpy.ndarray of int64, shape (3,)
        ``qpos`` and ``qvel`` addresses of ``body_x, body_y, body_yaw``.
    theta_qpos, theta_dof, b_qpos, b_dof : numpy.ndarray of int64, shape (n,)
        Addresses of each boom's hinge and slide.
    actuator : numpy.ndarray of int64, shape (n, 2)
        Actuator ids of ``(force{i}, torque{i})``.
    grip_eq, grip_site : numpy.ndarray of int64, shape (n, n_anchors)
        Connect equality and grip site of boom i on anchor j.
    hold_eq : numpy.ndarray of int64, shape (3,)
        The body-holding joint equalities (x, y, yaw).
    tip_site, shoulder_site, anchor_site : numpy.ndarray of int64
        Site ids, shapes (n,), (n,), (n_anchors,).
    """

    body_qpos: np.ndarray
    body_dof: np.ndarray
    theta_qpos: np.ndarray
    theta_dof: np.ndarray
    b_qpos: np.ndarray
    b_dof: np.ndarray
    actuator: np.ndarray
    grip_eq: np.ndarray
    grip_site: np.ndarray
    hold_eq: np.ndarray
    tip_site: np.ndarray
    shoulder_site: np.ndarray
    anchor_site: np.ndarray

    @classmethod
    def of(cls, model) -> MjIndex:
        """Look the names of :func:`build_mjcf` up in a compiled ``mujoco.MjModel``."""
        import mujoco

        def ids(kind, names):
            out = np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=np.int64)
            missing = [n for n, k in zip(names, out) if k < 0]
            if missing:
                raise ValueError(f"not a reachbot model: no {kind.name[6:].lower()} {missing[0]!r}")
            return out

        J, S, E, A = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE,
                      mujoco.mjtObj.mjOBJ_EQUALITY, mujoco.mjtObj.mjOBJ_ACTUATOR)
        body_j = ids(J, ["body_x", "body_y", "body_yaw"])
        n = sum(1 for k in range(model.njnt)
                if (mujoco.mj_id2name(model, J, k) or "").startswith("theta"))
        theta_j = ids(J, [f"theta{i}" for i in range(n)])
        b_j = ids(J, [f"b{i}" for i in range(n)])
        anchor_site = np.array([k for k in range(model.nsite)
                                if (mujoco.mj_id2name(model, S, k) or "").startswith("anchor")],
                               dtype=np.int64)
        n_anchors = len(anchor_site)
        anchor_site = ids(S, [f"anchor{j}" for j in range(n_anchors)])
        pairs = [[f"grip{i}_{j}" for j in range(n_anchors)] for i in range(n)]
        return cls(
            body_qpos=model.jnt_qposadr[body_j].astype(np.int64),
            body_dof=model.jnt_dofadr[body_j].astype(np.int64),
            theta_qpos=model.jnt_qposadr[theta_j].astype(np.int64),
            theta_dof=model.jnt_dofadr[theta_j].astype(np.int64),
            b_qpos=model.jnt_qposadr[b_j].astype(np.int64),
            b_dof=model.jnt_dofadr[b_j].astype(np.int64),
            actuator=ids(A, [a for i in range(n) for a in (f"force{i}", f"torque{i}")]
                         ).reshape(n, 2),
            grip_eq=np.array([ids(E, row) for row in pairs], dtype=np.int64).reshape(n, n_anchors),
            grip_site=np.array([ids(S, row) for row in pairs], dtype=np.int64).reshape(n, n_anchors),
            hold_eq=ids(E, ["hold_x", "hold_y", "hold_yaw"]),
            tip_site=ids(S, [f"tip{i}" for i in range(n)]),
            shoulder_site=ids(S, [f"shoulder{i}" for i in range(n)]),
            anchor_site=anchor_site,
        )


def _f(v: float) -> str:
    """A float written so that it reads back to the same double."""
    return repr(float(v))


def _v(*values) -> str:
    return " ".join(_f(v) for v in values)


def start_joints(scenario) -> tuple[np.ndarray, np.ndarray]:
    """Joint values of the start stance: ``(b, theta)`` of each boom, shapes (n,), (n,).

    Computed by :func:`reachbot.model.kinematics.boom_joints` from the start pose and the anchor
    each boom holds, so that every tip is exactly on its anchor.
    """
    from reachbot.model.kinematics import boom_joints

    corners = scenario.robot.shoulders()
    anchors = np.asarray(scenario.world.anchors, float)
    x, y, phi = scenario.start.body
    b = np.empty(len(corners))
    th = np.empty(len(corners))
    for i, a in enumerate(scenario.start.grasp):
        b[i], th[i] = boom_joints(x, y, phi, corners[i, 0], corners[i, 1], anchors[a, 0], anchors[a, 1])
    return b, th


def start_qpos(scenario) -> np.ndarray:
    """The start state's ``qpos`` in the model's joint order (body x, y, yaw; then per boom theta,
    b), the ``start`` keyframe."""
    b, th = start_joints(scenario)
    q = list(scenario.start.body)
    for i in range(len(b)):
        q += [th[i], b[i]]
    return np.array(q, float)


def plant_masses(scenario) -> tuple[float, float]:
    """True body mass (kg) and inertia (kg m^2) of the plant, as in
    :func:`reachbot.simulation.runner.parameter_vector`."""
    r, sim = scenario.robot, scenario.sim
    inertia_scale = sim.inertia_scale if sim.inertia_scale is not None else sim.mass_scale
    return r.body_mass * sim.mass_scale, r.inertia * inertia_scale


def build_mjcf(scenario, boom_mass: float = BOOM_MASS, *, ee_inertia: float | None = None,
               constraint_steps: float = CONSTRAINT_STEPS, solimp=SOLIMP,
               tolerance: float = TOLERANCE, iterations: int = ITERATIONS,
               visual_booms: bool = True) -> str:
    """The MJCF text of a scenario's robot, walls and anchors (see the module docstring); a 3D
    scenario's is :func:`reachbot.mujoco.mjcf3d.build_mjcf3`'s.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
    boom_mass : float
        Mass of each boom, kg (> 0); at the shoulder, radius of gyration :data:`BOOM_GYRATION`.
    ee_inertia : float or None
        Moment of inertia of each end-effector about its centre, kg m^2 (> 0; ``None``:
        :data:`EE_INERTIA`, in 3D :data:`reachbot.mujoco.mjcf3d.EE_INERTIA3`).
    constraint_steps : float
        Time constant of the grip and hold constraints in steps of ``sim.dt`` (``solref``).
    solimp : sequence of 5 floats
        MuJoCo ``solimp`` of those constraints.
    tolerance : float
        Constraint solver tolerance.
    iterations : int
        Constraint solver iteration cap.
    visual_booms : bool
        Draw the booms as tendons (for the viewer; no effect on the dynamics).

    Returns
    -------
    str
        The XML text; ``mujoco.MjModel.from_xml_string`` compiles it.
    """
    if scenario.dimension == 3:
        from reachbot.mujoco.mjcf3d import EE_INERTIA3, build_mjcf3

        return build_mjcf3(scenario, boom_mass,
                           ee_inertia=EE_INERTIA3 if ee_inertia is None else ee_inertia,
                           constraint_steps=constraint_steps, solimp=solimp, tolerance=tolerance,
                           iterations=iterations, visual_booms=visual_booms)
    if ee_inertia is None:
        ee_inertia = EE_INERTIA
    if not boom_mass > 0.0 or not ee_inertia > 0.0:
        raise ValueError("boom_mass and ee_inertia must be positive")
    r, sim, world = scenario.robot, scenario.sim, scenario.world
    corners = r.shoulders()
    n = len(corners)
    anchors = np.asarray(world.anchors, float)
    x0, y0, phi0 = (float(v) for v in scenario.start.body)
    b0, th0 = start_joints(scenario)
    mass, inertia = plant_masses(scenario)
    dt = sim.dt
    integrator = {"rk4": "RK4", "euler": "Euler"}[sim.integrator]
    solref = f"{_f(constraint_steps * dt)} 1"
    imp = _v(*solimp)
    c, s = math.cos(phi0), math.sin(phi0)
    grasp = list(scenario.start.grasp)

    walls = np.asarray(world.walls, float).reshape(-1, 4) if world.walls else np.zeros((0, 4))
    pts = np.vstack([anchors, walls[:, :2], walls[:, 2:], [[x0, y0]]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    extent = max(float(np.max(hi - lo)), 1.0)

    out = []
    w = out.append
    w(f'<mujoco model={quoteattr("reachbot-" + scenario.name)}>')
    w(f"  <!-- planar ReachBot of scenario {scenario.name!r}, written by reachbot "
      "(see reachbot.mujoco.mjcf). Units SI, angles rad. -->")
    w('  <compiler angle="radian" autolimits="true"/>')
    w(f'  <option timestep="{_f(dt)}" gravity="0 0 0" integrator="{integrator}" solver="Newton" '
      f'iterations="{int(iterations)}" tolerance="{_f(tolerance)}">')
    w('    <flag contact="disable"/>')
    w("  </option>")
    w(f'  <statistic center="{_v(center[0], center[1], 0.0)}" extent="{_f(extent)}"/>')
    w('  <visual><global azimuth="-90" elevation="-89" offwidth="1600" offheight="1200"/></visual>')
    w("  <default>")
    w('    <geom contype="0" conaffinity="0"/>')
    w(f'    <equality solref="{solref}" solimp="{imp}"/>')
    w("  </default>")
    w("  <worldbody>")
    w(f'    <camera name="top" pos="{_v(center[0], center[1], 0.8 * extent)}" xyaxes="1 0 0 0 1 0"/>')
    for k, (ax_, ay_, bx_, by_) in enumerate(walls):
        length = math.hypot(bx_ - ax_, by_ - ay_)
        ang = math.atan2(by_ - ay_, bx_ - ax_)
        w(f'    <geom name="wall{k}" type="box" pos="{_v(0.5 * (ax_ + bx_), 0.5 * (ay_ + by_), 0.0)}" '
          f'euler="{_v(0.0, 0.0, ang)}" size="{_v(0.5 * length, 0.5 * WALL_THICKNESS, 0.05)}" '
          'rgba="0.55 0.55 0.55 1"/>')
    for j, (ax_, ay_) in enumerate(anchors):
        w(f'    <site name="anchor{j}" pos="{_v(ax_, ay_, 0.0)}" size="{_f(ANCHOR_RADIUS)}" '
          'rgba="0.95 0.95 0.95 1"/>')
    for i in range(n):
        for j, (ax_, ay_) in enumerate(anchors):
            w(f'    <site name="grip{i}_{j}" pos="{_v(ax_, ay_, 0.0)}" size="0.01" group="5"/>')
    # The body frame is placed at the start pose; the slide axes are the world axes written in
    # that frame, so that qpos of body_x and body_y are world coordinates.
    w(f'    <body name="body" pos="{_v(x0, y0, 0.0)}" euler="{_v(0.0, 0.0, phi0)}">')
    w(f'      <joint name="body_x" type="slide" axis="{_v(c, -s, 0.0)}" ref="{_f(x0)}"/>')
    w(f'      <joint name="body_y" type="slide" axis="{_v(s, c, 0.0)}" ref="{_f(y0)}"/>')
    w(f'      <joint name="body_yaw" type="hinge" axis="0 0 1" ref="{_f(phi0)}"/>')
    w(f'      <inertial pos="0 0 0" mass="{_f(mass)}" diaginertia="{_v(inertia, inertia, inertia)}"/>')
    length, width = r.body_size
    w(f'      <geom name="body" type="box" size="{_v(0.5 * length, 0.5 * width, 0.03)}" '
      'rgba="0.96 0.86 0.54 1"/>')
    bi = boom_mass * BOOM_GYRATION ** 2
    rgba = [BOOM_RGBA[i % len(BOOM_RGBA)] for i in range(n)]
    for i in range(n):
        cx, cy = corners[i]
        w(f'      <body name="boom{i}" pos="{_v(cx, cy, 0.0)}" euler="{_v(0.0, 0.0, th0[i])}">')
        w(f'        <joint name="theta{i}" type="hinge" axis="0 0 1" ref="{_f(th0[i])}"/>')
        w(f'        <inertial pos="0 0 0" mass="{_f(boom_mass)}" diaginertia="{_v(bi, bi, bi)}"/>')
        w(f'        <site name="shoulder{i}" size="0.015"/>')
        w(f'        <body name="ee{i}" pos="{_v(b0[i], 0.0, 0.0)}">')
        w(f'          <joint name="b{i}" type="slide" axis="1 0 0" ref="{_f(b0[i])}"/>')
        w(f'          <inertial pos="0 0 0" mass="{_f(r.end_effector_mass)}" '
          f'diaginertia="{_v(ee_inertia, ee_inertia, ee_inertia)}"/>')
        w(f'          <geom name="ee{i}" type="sphere" size="{_f(EE_RADIUS)}" rgba="{rgba[i]}"/>')
        w(f'          <site name="tip{i}" size="0.01"/>')
        w("        </body>")
        w("      </body>")
    w("    </body>")
    w("  </worldbody>")
    if visual_booms:
        w("  <tendon>")
        for i in range(n):
            w(f'    <spatial name="boom{i}" width="0.012" rgba="{rgba[i]}">'
              f'<site site="shoulder{i}"/><site site="tip{i}"/></spatial>')
        w("  </tendon>")
    w("  <equality>")
    for i in range(n):
        for j in range(len(anchors)):
            active = "true" if grasp[i] == j else "false"
            w(f'    <connect name="grip{i}_{j}" site1="tip{i}" site2="grip{i}_{j}" active="{active}"/>')
    for name, joint in (("hold_x", "body_x"), ("hold_y", "body_y"), ("hold_yaw", "body_yaw")):
        w(f'    <joint name="{name}" joint1="{joint}" polycoef="0 0 0 0 0" active="false"/>')
    w("  </equality>")
    w("  <actuator>")
    for i in range(n):
        w(f'    <motor name="force{i}" joint="b{i}" gear="1" ctrllimited="true" '
          f'ctrlrange="{_v(-r.prismatic_force_limit, r.prismatic_force_limit)}"/>')
        w(f'    <motor name="torque{i}" joint="theta{i}" gear="1" ctrllimited="true" '
          f'ctrlrange="{_v(-r.revolute_torque_limit, r.revolute_torque_limit)}"/>')
    w("  </actuator>")
    q = start_qpos(scenario)
    w("  <keyframe>")
    w(f'    <key name="start" qpos="{_v(*q)}"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return "\n".join(out) + "\n"


def load_model(scenario, boom_mass: float = BOOM_MASS, **options):
    """Compile a scenario's model and a data object at its start state (a 3D scenario's:
    :func:`reachbot.mujoco.mjcf3d.load_model3`, whose index is a
    :class:`~reachbot.mujoco.mjcf3d.MjIndex3`).

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
    boom_mass : float
        See :func:`build_mjcf`.
    **options
        Further keywords of :func:`build_mjcf`.

    Returns
    -------
    model : mujoco.MjModel
    data : mujoco.MjData
        Reset to the ``start`` keyframe, with ``mj_forward`` applied.
    index : MjIndex
    """
    if scenario.dimension == 3:
        from reachbot.mujoco.mjcf3d import load_model3

        return load_model3(scenario, boom_mass, **options)
    import mujoco

    model = mujoco.MjModel.from_xml_string(build_mjcf(scenario, boom_mass, **options))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return model, data, MjIndex.of(model)
