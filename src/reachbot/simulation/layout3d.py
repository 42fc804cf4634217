"""Array layouts of the spatial (3D) simulator: the shared declarations of
:mod:`reachbot.simulation.layout`, extended. The parameters (:data:`PARAMS`) are
:data:`reachbot.simulation.layout.COMMON_PARAMS` (constants ``P_*``, at the planar offsets), then
the spatial ones (``P3_*``); the integer run state (:data:`ISTATE`) is the shared ``S_*`` then
``S3_*``; the plant state is :data:`STATE` (``Y_*``); the log is :data:`LOG_SCALARS` (``C3_*``),
then one block of :data:`LOG_BOOM` per boom (``B3_*`` within the block), each placing the shared
columns of one meaning among the spatial ones. :data:`LAYOUT` derives every size, column name and
file type; the number of booms is a run-time size (``columns(n)``), so a robot with any number of
booms shares one compiled loop.

The per-boom description (shoulder positions, shoulder axes, joint ranges, effort limits) is
passed to the kernel as arrays of their own (:func:`reachbot.simulation.model.robot_arrays`).
"""

from __future__ import annotations

from reachbot.simulation.layout import (
    COMMON_PARAMS, RUN_STATE, SHARED_BOOM, SHARED_SCALARS, Column, Layout, Slot, columns_of,
    register,
)

# --- parameter vector (float64, reachbot.simulation.model.parameter_vector) ------------------
PARAMS = COMMON_PARAMS + (
    Slot("P3_INERTIA", 9, "kg m^2", "modelled inertia tensor, body frame, row-major",
         source="robot.inertia"),
    Slot("P3_INERTIA_TRUE", 9, "kg m^2", "plant inertia tensor, body frame, row-major"),
    Slot("P3_INERTIA_TRUE_INV", 9, "1/(kg m^2)", "its inverse"),
    Slot("P3_GRAVITY", 3, "m/s^2", "gravity, world frame", source="world.gravity"),
    Slot("P3_KP", 6, "1/s^2", "body gains on position (3) and attitude (3)",
         source="controller.body_kp"),
    Slot("P3_KD", 6, "1/s", "body gains on velocity (3) and angular velocity (3)",
         source="controller.body_kd"),
    Slot("P3_EE_KP", 3, "N m/rad, N m/rad, N/m", "end-effector gains on (alpha, beta, b)",
         source="controller.ee_kp"),
    Slot("P3_EE_KD", 3, "N m s/rad, N m s/rad, N s/m", "end-effector damping",
         source="controller.ee_kd"),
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
LOG_SCALARS = columns_of(
    "C3_", SHARED_SCALARS, "t", "stage", "waypoint", "target",
    # body_x ... body_wz: the kernel writes the 13 body state entries in this order
    "body_x", "body_y",
    Column("body_z", "C3_BODY_Z", "m", "body position"),
    Column("body_qw", "C3_BODY_QW", "", "body attitude quaternion, scalar part"),
    Column("body_qx", "C3_BODY_QX", "", "body attitude quaternion"),
    Column("body_qy", "C3_BODY_QY", "", "body attitude quaternion"),
    Column("body_qz", "C3_BODY_QZ", "", "body attitude quaternion"),
    "body_vx", "body_vy",
    Column("body_vz", "C3_BODY_VZ", "m/s", "body velocity"),
    Column("body_wx", "C3_BODY_WX", "rad/s", "body angular velocity, world frame"),
    Column("body_wy", "C3_BODY_WY", "rad/s", "body angular velocity, world frame"),
    Column("body_wz", "C3_BODY_WZ", "rad/s", "body angular velocity, world frame"),
    # ref_x ... ref_qz: the 7 entries of the active body target in this order
    "ref_x", "ref_y",
    Column("ref_z", "C3_REF_Z", "m", "active body target", "step"),
    Column("ref_qw", "C3_REF_QW", "", "active body target attitude", "step"),
    Column("ref_qx", "C3_REF_QX", "", "active body target attitude", "step"),
    Column("ref_qy", "C3_REF_QY", "", "active body target attitude", "step"),
    Column("ref_qz", "C3_REF_QZ", "", "active body target attitude", "step"),
    "ee_boom", "ee_ref_x", "ee_ref_y",
    Column("ee_ref_z", "C3_EE_REF_Z", "m", "active tip target (NaN in a body stage)", "step"),
    Column("pos_error", "C3_POS_ERROR", "m", "|body position - active body target|"),
    Column("att_error", "C3_ATT_ERROR", "rad", "rotation angle of the attitude error"),
    "fos", "fos_boom", "fos_mode",
)
LOG_BOOM = columns_of(
    "B3_", SHARED_BOOM,
    # az{i} ... b_dot{i}: joints then rates in this order
    Column("az{i}", "B3_AZ", "rad", "azimuth joint"),
    Column("el{i}", "B3_EL", "rad", "elevation joint"),
    "b{i}",
    Column("az_dot{i}", "B3_AZ_DOT", "rad/s", "azimuth rate"),
    Column("el_dot{i}", "B3_EL_DOT", "rad/s", "elevation rate"),
    "b_dot{i}",
    # torque_az{i} ... force_cmd{i}: applied then commanded efforts in joint order
    Column("torque_az{i}", "B3_TORQUE_AZ", "N m", "applied azimuth torque"),
    Column("torque_el{i}", "B3_TORQUE_EL", "N m", "applied elevation torque"),
    "force{i}",
    Column("torque_az_cmd{i}", "B3_TORQUE_AZ_CMD", "N m", "commanded, before clipping"),
    Column("torque_el_cmd{i}", "B3_TORQUE_EL_CMD", "N m", "commanded, before clipping"),
    "force_cmd{i}", "tip{i}_x", "tip{i}_y",
    Column("tip{i}_z", "B3_TIPZ", "m", "tip position (the grip point when anchored)"),
    "attached{i}", "tension{i}", "lateral{i}", "grip_margin{i}", "fos{i}",
)

#: The spatial layout.
LAYOUT = Layout(PARAMS, ISTATE, LOG_SCALARS, LOG_BOOM, plant={"state": STATE})

#: Every offset constant by name; each is also a module constant (``P3_DT``, ``Y_Q``, ...).
OFFSETS, (N_PARAMS, N_ISTATE, N_STATE, L3_BOOM0, L3_BOOM_STRIDE) = register(
    globals(), PARAMS, ISTATE, STATE, LOG_SCALARS, LOG_BOOM)


columns = LAYOUT.columns
n_columns = LAYOUT.n_columns
int_types = LAYOUT.int_types
piecewise_constant = LAYOUT.piecewise_constant
column_docs = LAYOUT.column_docs
new_istate = LAYOUT.new_istate

#: Transitional: the names these slots had before the shared declaration, still imported by
#: :mod:`reachbot.mujoco.plant3d` (the shared parameters ``P3_DT``, ... and ``B3_B_DOT``).
globals().update({"P3_" + s.name[2:]: OFFSETS[s.name] for s in COMMON_PARAMS})
B3_B_DOT = B3_BDOT

if __doc__ is not None:  # (python -OO strips docstrings)
    __doc__ += "\n" + LAYOUT.describe() + "\n"
