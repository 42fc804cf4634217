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
#: Moment of inertia of an end-effector about its own centre, kg m^2, per dimension (a point
#: mass would be 0; MuJoCo needs more than 1e-15). In the plane, against ``m b^2`` of a 1 kg
#: end-effector on a metre-long boom, 1e-6 is a 1e-6 effect. In 3D the end-effector turns with
#: both shoulder joints, and at 1e-6 its rotational inertia moved one end-effector target switch
#: of the ``module`` traversal by a step (after which the bodies differ by 0.18 mm at equal times;
#: 6e-9 m at 1e-9, every switch at the same step), hence 1e-9 there.
EE_INERTIA = {2: 1e-6, 3: 1e-9}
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
    """Where the ReachBot quantities live in a compiled model of :func:`build_mjcf`, in either
    dimension.

    The boom joints and their actuators are in the column order of the dimension's efforts
    array: planar ``(b, theta)`` (the force on the slide, the torque on the hinge), 3D
    ``(alpha, beta, b)`` (azimuth and elevation torques, the force on the slide), so that
    ``data.ctrl[index.actuator]`` is the efforts array.

    Attributes
    ----------
    dimension : int
        2 or 3.
    body_qpos, body_dof : numpy.ndarray of int64
        ``qpos`` and ``qvel`` addresses of the body's coordinates: planar (3,), (3,) of
        ``body_x, body_y, body_yaw``; 3D (7,), (6,) of the free joint ``body`` (``(p, q)`` and
        ``(v, omega_r)``, the angular velocity in the body frame).
    joint_qpos, joint_dof, actuator : numpy.ndarray of int64, shape (n, k)
        Addresses and actuator ids of each boom's k joints (k = 2 planar, 3 in 3D), in the
        order above.
    grip_eq, grip_site : numpy.ndarray of int64, shape (n, n_anchors)
        Connect equality and grip site of boom i on anchor j (-1: an anchoring the model does
        not have).
    hold_eq : numpy.ndarray of int64, shape (3,) or (0,)
        The planar body-holding joint equalities (x, y, yaw); none in 3D (no held body).
    tip_site, shoulder_site, anchor_site : numpy.ndarray of int64
        Site ids, shapes (n,), (n,), (n_anchors,).
    terrain_geom : int
        The 3D terrain geom (-1: none, always in the plane).
    """

    dimension: int
    body_qpos: np.ndarray
    body_dof: np.ndarray
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    actuator: np.ndarray
    grip_eq: np.ndarray
    grip_site: np.ndarray
    hold_eq: np.ndarray
    tip_site: np.ndarray
    shoulder_site: np.ndarray
    anchor_site: np.ndarray
    terrain_geom: int

    @classmethod
    def of(cls, model) -> MjIndex:
        """Look the names of :func:`build_mjcf` up in a compiled ``mujoco.MjModel`` (a 3D model
        has the free joint ``body``, a planar one the joints ``body_x, body_y, body_yaw``)."""
        import mujoco

        J, S, E, A, G = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE,
                         mujoco.mjtObj.mjOBJ_EQUALITY, mujoco.mjtObj.mjOBJ_ACTUATOR,
                         mujoco.mjtObj.mjOBJ_GEOM)

        def ids(kind, names):
            out = np.array([mujoco.mj_name2id(model, kind, nm) for nm in names], dtype=np.int64)
            missing = [nm for nm, k in zip(names, out) if k < 0]
            if missing:
                raise ValueError(f"not a reachbot model: no {kind.name[6:].lower()} "
                                 f"{missing[0]!r}")
            return out

        def count(kind, prefix, total):
            names = (mujoco.mj_id2name(model, kind, k) or "" for k in range(total))
            return sum(1 for nm in names if nm.startswith(prefix) and nm[len(prefix):].isdigit())

        free = mujoco.mj_name2id(model, J, "body")
        if free >= 0:
            if model.jnt_type[free] != mujoco.mjtJoint.mjJNT_FREE:
                raise ValueError("not a reachbot model: joint 'body' is not free")
            dimension, joints, motors = 3, ("az", "el", "b"), ("torque_az", "torque_el", "force")
            qa, da = int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free])
            body_qpos, body_dof = np.arange(qa, qa + 7), np.arange(da, da + 6)
            hold_eq = np.zeros(0, dtype=np.int64)
        else:
            dimension, joints, motors = 2, ("b", "theta"), ("force", "torque")
            body_j = ids(J, ["body_x", "body_y", "body_yaw"])
            body_qpos, body_dof = model.jnt_qposadr[body_j], model.jnt_dofadr[body_j]
            hold_eq = ids(E, ["hold_x", "hold_y", "hold_yaw"])
        n = count(J, "az" if dimension == 3 else "theta", model.njnt)
        na = count(S, "anchor", model.nsite)
        k = len(joints)
        jid = ids(J, [f"{p}{i}" for i in range(n) for p in joints]).reshape(n, k)
        grip_eq = np.full((n, na), -1, dtype=np.int64)
        grip_site = np.full((n, na), -1, dtype=np.int64)
        for i in range(n):
            for j in range(na):
                e = mujoco.mj_name2id(model, E, f"grip{i}_{j}")
                if e >= 0:
                    grip_eq[i, j] = e
                    grip_site[i, j] = ids(S, [f"grip{i}_{j}"])[0]
        return cls(
            dimension=dimension,
            body_qpos=np.asarray(body_qpos, dtype=np.int64),
            body_dof=np.asarray(body_dof, dtype=np.int64),
            joint_qpos=model.jnt_qposadr[jid].astype(np.int64),
            joint_dof=model.jnt_dofadr[jid].astype(np.int64),
            actuator=ids(A, [f"{p}{i}" for i in range(n) for p in motors]).reshape(n, k),
            grip_eq=grip_eq, grip_site=grip_site, hold_eq=hold_eq,
            tip_site=ids(S, [f"tip{i}" for i in range(n)]),
            shoulder_site=ids(S, [f"shoulder{i}" for i in range(n)]),
            anchor_site=ids(S, [f"anchor{j}" for j in range(na)]),
            terrain_geom=int(mujoco.mj_name2id(model, G, "terrain")),
        )


def _f(v: float) -> str:
    """A float written so that it reads back to the same double."""
    return repr(float(v))


def _v(*values) -> str:
    return " ".join(_f(v) for v in values)


def start_joints(scenario) -> np.ndarray:
    """Joint values of each boom at the start stance, shape (n, k), in the efforts' column order
    (planar ``(b, theta)``, 3D ``(alpha, beta, b)``; m and rad): each tip exactly on the anchor
    its boom holds, by the model's inverse kinematics (planar
    :func:`reachbot.model.kinematics.boom_joints`, 3D :func:`reachbot.model.spatial.boom_triad`).
    """
    anchors = np.asarray(scenario.world.anchors, float)
    if scenario.dimension == 2:
        from reachbot.model.kinematics import boom_joints

        corners = scenario.robot.shoulders()
        x, y, phi = scenario.start.body
        return np.array([boom_joints(x, y, phi, corners[i, 0], corners[i, 1], anchors[a, 0],
                                     anchors[a, 1])
                         for i, a in enumerate(scenario.start.grasp)], float).reshape(-1, 2)
    from reachbot.model.spatial import boom_triad, quat_to_matrix, shoulder_axes, shoulder_world
    from reachbot.simulation.model import robot_arrays

    arr = robot_arrays(scenario.robot)
    p = np.asarray(scenario.start.body, float)
    q = np.asarray(scenario.start.attitude, float)
    R = np.empty((3, 3))
    quat_to_matrix(q / np.linalg.norm(q), R)
    W, tri, c = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    out = np.empty((len(arr["shoulders"]), 3))
    for i, a in enumerate(scenario.start.grasp):
        shoulder_world(p, R, arr["shoulders"], i, c)
        shoulder_axes(R, arr["axes"], i, W)
        d = anchors[a] - c
        out[i] = boom_triad(W, d[0], d[1], d[2], tri)[:3]
    return out


def start_qpos(scenario) -> np.ndarray:
    """The start state's ``qpos`` (the ``start`` keyframe and ``qpos0``): the body's coordinates
    (planar ``x, y, yaw``; 3D the free joint's ``(p, q)``, ``q`` normalised), then each boom's
    joints in the model's joint order (planar ``theta, b``; 3D ``alpha, beta, b``)."""
    joints = start_joints(scenario)
    if scenario.dimension == 2:
        return np.concatenate([np.asarray(scenario.start.body, float), joints[:, ::-1].ravel()])
    q = np.asarray(scenario.start.attitude, float)
    return np.concatenate([np.asarray(scenario.start.body, float), q / np.linalg.norm(q),
                           joints.ravel()])


def plant_masses(scenario):
    """True body mass (kg) and inertia of the plant (planar kg m^2 about the centre of mass; 3D
    the tensor (3, 3), kg m^2, body frame): ``robot.body_mass`` times ``sim.mass_scale`` and the
    inertia times ``sim.inertia_scale`` (default the mass scale), as in
    :func:`reachbot.simulation.model.parameter_vector`."""
    r, sim = scenario.robot, scenario.sim
    inertia_scale = sim.inertia_scale if sim.inertia_scale is not None else sim.mass_scale
    return r.body_mass * sim.mass_scale, r.inertia * inertia_scale


def build_mjcf(scenario, boom_mass: float = BOOM_MASS, *, ee_inertia: float | None = None,
               constraint_steps: float = CONSTRAINT_STEPS, solimp=SOLIMP,
               tolerance: float = TOLERANCE, iterations: int = ITERATIONS,
               visual_booms: bool = True, **options) -> str:
    """The MJCF text of a scenario's robot, walls and anchors (see the module docstring); a 3D
    scenario's is :func:`reachbot.mujoco.mjcf3d.build_mjcf3`'s.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario
    boom_mass : float
        Mass of each boom, kg (> 0); at the shoulder, radius of gyration :data:`BOOM_GYRATION`.
    ee_inertia : float or None
        Moment of inertia of each end-effector about its centre, kg m^2 (> 0; ``None``:
        :data:`EE_INERTIA` of the scenario's dimension).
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
    **options
        3D only: ``terrain`` (bool, the terrain mesh, visual only).

    Returns
    -------
    str
        The XML text; ``mujoco.MjModel.from_xml_string`` compiles it.
    """
    if ee_inertia is None:
        ee_inertia = EE_INERTIA[scenario.dimension]
    if scenario.dimension == 3:
        from reachbot.mujoco.mjcf3d import build_mjcf3

        return build_mjcf3(scenario, boom_mass, ee_inertia=ee_inertia,
                           constraint_steps=constraint_steps, solimp=solimp, tolerance=tolerance,
                           iterations=iterations, visual_booms=visual_booms, **options)
    if not boom_mass > 0.0 or not ee_inertia > 0.0:
        raise ValueError("boom_mass and ee_inertia must be positive")
    r, sim, world = scenario.robot, scenario.sim, scenario.world
    corners = r.shoulders()
    n = len(corners)
    anchors = np.asarray(world.anchors, float)
    x0, y0, phi0 = (float(v) for v in scenario.start.body)
    b0, th0 = start_joints(scenario).T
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
    """Compile a scenario's model (either dimension) and a data object at its start state.

    Parameters
    ----------
    scenario : reachbot.scenario.Scenario or reachbot.scenario.spatial.Scenario3D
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
    import mujoco

    model = mujoco.MjModel.from_xml_string(build_mjcf(scenario, boom_mass, **options))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return model, data, MjIndex.of(model)
