"""Array layouts of the spatial (3D) simulator, declared as :mod:`reachbot.simulation.layout`
declares the planar ones: parameters (:data:`PARAMS`, constants ``P3_*``), integer run state
(:data:`ISTATE`, the shared ``S_*`` then ``S3_*``) and the log (:data:`LOG_SCALARS`, ``C3_*``, then one block of
:data:`LOG_BOOM` per boom, ``B3_*`` within the block). Every offset, size, column name and file
type is derived from these declarations by the functions of :mod:`reachbot.simulation.layout`;
the number of booms is a run-time size (``log_columns(n)``), so a robot with any number of booms
shares one compiled loop.

The per-boom description (shoulder positions, shoulder axes, joint ranges, effort limits) is
passed to the kernel as arrays of their own (:func:`reachbot.simulation.runner3d.robot_arrays`).
"""

from __future__ import annotations

import numpy as np

from reachbot.simulation.layout import RUN_STATE, Column, Slot, describe, register
from reachbot.simulation.layout import log_columns as _log_columns

# --- parameter vector (float64, reachbot.simulation.runner3d.parameter_vector) ------------------
PARAMS = (
    Slot("P3_DT", 1, "s", "time step"),
    Slot("P3_INTEGRATOR", 1, "", "0 RK4, 1 explicit Euler"),
    Slot("P3_CLIP", 1, "", "1.0 clips commands to the limits"),
    Slot("P3_DIST", 1, "", "force distribution, reachbot.control.spatial.METHODS3"),
    Slot("P3_MASS", 1, "kg", "modelled body mass"),
    Slot("P3_MASS_TRUE", 1, "kg", "plant body mass"),
    Slot("P3_EE_MASS", 1, "kg", "end-effector mass"),
    Slot("P3_INERTIA", 9, "kg m^2", "modelled inertia tensor, body frame, row-major"),
    Slot("P3_INERTIA_TRUE", 9, "kg m^2", "plant inertia tensor, body frame, row-major"),
    Slot("P3_INERTIA_TRUE_INV", 9, "1/(kg m^2)", "its inverse"),
    Slot("P3_GRAVITY", 3, "m/s^2", "gravity, world frame"),
    Slot("P3_POS_TOL", 1, "m", "switching tolerance on position"),
    Slot("P3_SPEED_TOL", 1, "m/s", "switching tolerance on speed"),
    Slot("P3_ANG_TOL", 1, "rad", "switching tolerance on the attitude error's angle"),
    Slot("P3_ANGSPEED_TOL", 1, "rad/s", "switching tolerance on angular speed"),
    Slot("P3_NOISE", 1, "N or N m", "process noise standard deviation"),
    Slot("P3_MAX_SPEED", 1, "m/s", "body speed beyond which the run counts as diverged"),
    Slot("P3_KP", 6, "1/s^2", "body gains on position (3) and attitude (3)"),
    Slot("P3_KD", 6, "1/s", "body gains on velocity (3) and angular velocity (3)"),
    Slot("P3_EE_KP", 3, "N m/rad, N m/rad, N/m", "end-effector gains on (alpha, beta, b)"),
    Slot("P3_EE_KD", 3, "N m s/rad, N m s/rad, N s/m", "end-effector damping"),
    Slot("P3_GRIP_RELEASE", 1, "", "1.0: a grip whose embedded cone is exceeded lets go"),
    Slot("P3_SLIP_TOL", 1, "N", "margin below -tolerance counts as exceeded"),
    Slot("P3_MU", 1, "", "grip friction coefficient"),
    Slot("P3_ADHESION", 1, "N", "grip tensile capacity"),
    Slot("P3_FAIL_BOOM", 1, "", "boom whose grip is made to let go (-1: none)"),
    Slot("P3_FAIL_WP", 1, "", "1-based body waypoint during which it lets go"),
    Slot("P3_FAIL_DELAY", 1, "s", "after that waypoint starts"),
    Slot("P3_DETECT_DELAY", 1, "s", "between a grip letting go and the controller knowing it"),
    Slot("P3_REGRASP", 1, "", "1.0: after the body waypoint, the boom grips its lost anchor again"),
    # the boom section, as the planar P_AREA ... P_KNOCKDOWN (reachbot.model.structure.boom_fos)
    Slot("P3_AREA", 1, "m^2", "boom section area"),
    Slot("P3_EI", 1, "N m^2", "E I_min of the boom section"),
    Slot("P3_S_MIN", 1, "m^3", "smaller section modulus"),
    Slot("P3_SIGMA_Y", 1, "Pa", "yield strength"),
    Slot("P3_K_FACTOR", 1, "", "effective-length factor of Euler buckling"),
    Slot("P3_KNOCKDOWN", 1, "", "buckling knock-down"),
)

# --- integer run state (int64) ------------------------------------------------------------------
#: The shared slots of the waypoint state machine (:data:`reachbot.simulation.layout.RUN_STATE`,
#: constants ``S_*`` at the planar offsets, :mod:`reachbot.simulation.state_machine`), then the
#: spatial loop's own.
ISTATE = RUN_STATE + (
    Slot("S3_MOVING", 1, "", "the boom without a grip whose end-effector is in the plant state "
         "(the moving boom, or one that let go; -1: all anchored)", -1),
)

# --- the state vector of the plant (float64) ----------------------------------------------------
STATE = (
    Slot("Y_P", 3, "m", "body centre of mass, world frame"),
    Slot("Y_Q", 4, "", "body attitude, unit quaternion (w, x, y, z), body to world"),
    Slot("Y_V", 3, "m/s", "centre-of-mass velocity, world frame"),
    Slot("Y_W", 3, "rad/s", "angular velocity, world frame"),
    Slot("Y_TIP", 3, "m", "free end-effector's position, world frame (unused when all grip)"),
    Slot("Y_TIPV", 3, "m/s", "its velocity"),
)

# --- log: scalars, then a block per boom ---------------------------------------------------------
LOG_SCALARS = (
    Column("t", "C3_T", "s", "time"),
    Column("stage", "C3_STAGE", "", "0 body, 1 end-effector (text in the file)", "int8"),
    Column("waypoint", "C3_WAYPOINT", "", "1-based waypoint of the active target", "int32"),
    Column("target", "C3_TARGET", "", "active target index", "int32"),
    # body_x ... body_wz: the kernel writes the 13 body state entries in this order
    Column("body_x", "C3_BODY_X", "m", "body position"),
    Column("body_y", "C3_BODY_Y", "m", "body position"),
    Column("body_z", "C3_BODY_Z", "m", "body position"),
    Column("body_qw", "C3_BODY_QW", "", "body attitude quaternion, scalar part"),
    Column("body_qx", "C3_BODY_QX", "", "body attitude quaternion"),
    Column("body_qy", "C3_BODY_QY", "", "body attitude quaternion"),
    Column("body_qz", "C3_BODY_QZ", "", "body attitude quaternion"),
    Column("body_vx", "C3_BODY_VX", "m/s", "body velocity"),
    Column("body_vy", "C3_BODY_VY", "m/s", "body velocity"),
    Column("body_vz", "C3_BODY_VZ", "m/s", "body velocity"),
    Column("body_wx", "C3_BODY_WX", "rad/s", "body angular velocity, world frame"),
    Column("body_wy", "C3_BODY_WY", "rad/s", "body angular velocity, world frame"),
    Column("body_wz", "C3_BODY_WZ", "rad/s", "body angular velocity, world frame"),
    # ref_x ... ref_qz: the 7 entries of the active body target in this order
    Column("ref_x", "C3_REF_X", "m", "active body target", "step"),
    Column("ref_y", "C3_REF_Y", "m", "active body target", "step"),
    Column("ref_z", "C3_REF_Z", "m", "active body target", "step"),
    Column("ref_qw", "C3_REF_QW", "", "active body target attitude", "step"),
    Column("ref_qx", "C3_REF_QX", "", "active body target attitude", "step"),
    Column("ref_qy", "C3_REF_QY", "", "active body target attitude", "step"),
    Column("ref_qz", "C3_REF_QZ", "", "active body target attitude", "step"),
    Column("ee_boom", "C3_EE_BOOM", "", "moving boom (-1 in a body stage)", "int8"),
    Column("ee_ref_x", "C3_EE_REF_X", "m", "active tip target (NaN in a body stage)", "step"),
    Column("ee_ref_y", "C3_EE_REF_Y", "m", "active tip target (NaN in a body stage)", "step"),
    Column("ee_ref_z", "C3_EE_REF_Z", "m", "active tip target (NaN in a body stage)", "step"),
    Column("pos_error", "C3_POS_ERROR", "m", "|body position - active body target|"),
    Column("att_error", "C3_ATT_ERROR", "rad", "rotation angle of the attitude error"),
    Column("fos", "C3_FOS", "", "the robot's factor of safety: the least over all booms"),
    Column("fos_boom", "C3_FOS_BOOM", "", "its boom", "int8"),
    Column("fos_mode", "C3_FOS_MODE", "", "its failure mode, reachbot.model.structure.MODE_*",
           "int8"),
)
LOG_BOOM = (
    # az{i} ... b_dot{i}: joints then rates in this order
    Column("az{i}", "B3_AZ", "rad", "azimuth joint"),
    Column("el{i}", "B3_EL", "rad", "elevation joint"),
    Column("b{i}", "B3_B", "m", "boom length"),
    Column("az_dot{i}", "B3_AZ_DOT", "rad/s", "azimuth rate"),
    Column("el_dot{i}", "B3_EL_DOT", "rad/s", "elevation rate"),
    Column("b_dot{i}", "B3_B_DOT", "m/s", "length rate"),
    # torque_az{i} ... force_cmd{i}: applied then commanded efforts in joint order
    Column("torque_az{i}", "B3_TORQUE_AZ", "N m", "applied azimuth torque"),
    Column("torque_el{i}", "B3_TORQUE_EL", "N m", "applied elevation torque"),
    Column("force{i}", "B3_FORCE", "N", "applied prismatic force"),
    Column("torque_az_cmd{i}", "B3_TORQUE_AZ_CMD", "N m", "commanded, before clipping"),
    Column("torque_el_cmd{i}", "B3_TORQUE_EL_CMD", "N m", "commanded, before clipping"),
    Column("force_cmd{i}", "B3_FORCE_CMD", "N", "commanded, before clipping"),
    Column("tip{i}_x", "B3_TIPX", "m", "tip position (the grip point when anchored)"),
    Column("tip{i}_y", "B3_TIPY", "m", "tip position (the grip point when anchored)"),
    Column("tip{i}_z", "B3_TIPZ", "m", "tip position (the grip point when anchored)"),
    Column("attached{i}", "B3_ATTACHED", "", "1 anchored, 0 free", "int8"),
    Column("tension{i}", "B3_TENSION", "N", "axial load -f_b (a massless boom carries its "
           "efforts)"),
    Column("lateral{i}", "B3_LATERAL", "N", "lateral load at the tip, |J^-T (tau_a, tau_b, 0)|"),
    Column("grip_margin{i}", "B3_GRIP_MARGIN", "N", "3D cone margin of the grip "
           "(reachbot.model.gripper.grip_margin3; NaN without a grip, and on the MuJoCo plant)"),
    Column("fos{i}", "B3_FOS", "", "factor of safety (reachbot.model.structure.boom_fos, inf "
           "unloaded): tension and the lateral load's magnitude, taken about the section's "
           "weaker axis (E I_min, S_min) as in the plane"),
)

#: Every offset constant by name; each is also a module constant (``P3_DT``, ``Y_Q``, ...).
OFFSETS, (N_PARAMS, N_ISTATE, N_STATE, L3_BOOM0, L3_BOOM_STRIDE) = register(
    globals(), PARAMS, ISTATE, STATE, LOG_SCALARS, LOG_BOOM)


def log_columns(n_booms: int) -> list:
    """``(name, Column)`` of each log column for ``n_booms`` booms, in row order."""
    return _log_columns(n_booms, LOG_SCALARS, LOG_BOOM)


def columns(n_booms: int) -> list[str]:
    """Log column names for ``n_booms`` booms."""
    return [name for name, _ in log_columns(n_booms)]


def n_columns(n_booms: int) -> int:
    """Log row width for ``n_booms`` booms."""
    return L3_BOOM0 + n_booms * L3_BOOM_STRIDE


def int_types(n_booms: int) -> dict:
    """File integer type of each integer column."""
    return {name: c.kind for name, c in log_columns(n_booms) if c.kind.startswith("int")}


def piecewise_constant(n_booms: int) -> tuple:
    """Float columns that change only when a target does (dictionary-encoded in the file)."""
    return tuple(name for name, c in log_columns(n_booms) if c.kind == "step")


def column_docs(n_booms: int) -> dict:
    """``(unit, doc)`` of every column by name."""
    return {name: (c.unit, c.doc) for name, c in log_columns(n_booms)}


def new_istate(log_every: int, max_steps: int) -> np.ndarray:
    """A fresh integer run state."""
    from reachbot.simulation.layout import initial

    s = initial(ISTATE, dtype=np.int64)
    s[OFFSETS["S_LOG_EVERY"]] = log_every
    s[OFFSETS["S_MAX_STEPS"]] = max_steps
    return s


if __doc__ is not None:
    __doc__ += f"""
Parameter vector (:data:`PARAMS`, {N_PARAMS} slots)::

{describe(PARAMS)}

Integer run state (:data:`ISTATE`, {N_ISTATE} slots)::

{describe(ISTATE)}

Plant state (:data:`STATE`, {N_STATE} slots)::

{describe(STATE)}

Log row: :data:`LOG_SCALARS` ({L3_BOOM0} columns), then for each boom a block of
:data:`LOG_BOOM` ({L3_BOOM_STRIDE} columns) at ``L3_BOOM0 + i * L3_BOOM_STRIDE``::

{describe(LOG_SCALARS)}

{describe(LOG_BOOM)}
"""
