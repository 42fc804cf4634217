"""Array layouts shared by the compiled kernel and the Python side: parameters, status, log."""

from __future__ import annotations

import numpy as np

N_BOOMS = 4

# --- parameter vector -------------------------------------------------------------------------
P_DT = 0
P_MASS = 1            # modelled body mass, kg
P_INERTIA = 2         # modelled body inertia, kg m^2
P_MASS_TRUE = 3       # plant body mass, kg
P_INERTIA_TRUE = 4    # plant body inertia, kg m^2
P_EE_MASS = 5         # end-effector mass, kg
P_FORCE_LIMIT = 6     # N
P_TORQUE_LIMIT = 7    # N m
P_CLIP = 8            # 1.0 clips commands to the limits
P_POS_TOL = 9
P_SPEED_TOL = 10
P_ANG_TOL = 11
P_ANGSPEED_TOL = 12
P_B_MIN = 13
P_B_MAX = 14
P_NOISE = 15          # N or N m
P_INTEGRATOR = 16     # 0 RK4, 1 explicit Euler
P_MAX_SPEED = 17      # body speed beyond which the run counts as diverged, m/s
P_COUPLED = 18        # 1.0: the body is free during end-effector movement (else held still)
P_DIST = 19           # force distribution, reachbot.control.distribution.METHODS
P_GRIP_RELEASE = 20   # 1.0: a grip whose embedded cone is exceeded lets go
P_SLIP_TOL = 21       # N: margin below -tolerance counts as exceeded
P_MU = 22             # grip friction coefficient
P_ADHESION = 23       # N: grip tensile capacity
P_AREA = 24           # m^2: boom section area
P_EI = 25             # N m^2: E I_min of the boom section
P_S_MIN = 26          # m^3: smaller section modulus
P_SIGMA_Y = 27        # Pa: yield strength
P_K_FACTOR = 28       # effective-length factor of Euler buckling
P_KNOCKDOWN = 29      # buckling knock-down
P_FAIL_BOOM = 30      # boom whose grip is made to let go (-1: none)
P_FAIL_WP = 31        # 1-based body waypoint during which it lets go
P_FAIL_DELAY = 32     # s after that waypoint starts
P_DETECT_DELAY = 33   # s between a grip letting go and the controller knowing it
P_REGRASP = 34        # 1.0: after the body waypoint, the boom grips its lost anchor again
N_PARAMS = 35

# --- integer run state --------------------------------------------------------------------------
S_TARGET = 0          # active target index
S_STEP = 1            # steps taken
S_STATUS = 2          # see STATUS_*
S_NLOG = 3            # rows logged
S_LOG_EVERY = 4       # steps between logged rows
S_MAX_STEPS = 5
S_FAIL_BOOM = 6       # boom that left its length range
S_FREE = 7            # boom that lost its grip outside an end-effector move (-1: none)
S_FREE_STEP = 8       # step at which it let go
S_FAILED = 9          # 1 once the scenario's forced grip failure has happened
S_WP_START = 10       # step at which the active waypoint began
S_REGRASP = 11        # 1 while the free boom moves back to its lost anchor
S_RELEASE_STEP = 12   # step of the first grip that let go (-1: none)
S_RELEASE_BOOM = 13   # its boom (-1: none)
S_REGRASP_STEP = 14   # step at which the first lost grip closed again (-1: not yet)
S_SLIPS = 15          # grips that let go because their cone was exceeded
S_DIST_BAD = 16       # steps on which the distribution was not optimal (pinv fallback)
S_DIST_FIRST = 17     # first such step (-1: none)
S_LOST_BOOM = 18      # boom whose grip was lost when a second one let go (-1: none)
S_DIST_LAST = 19      # status of the last step's force distribution (for rows logged before it)
S_LOST_CAUSE = 20     # why the run ended with a lost stance: see LOST_*
S_RELEASE_CAUSE = 21  # why the first grip let go: LOST_SLIP or LOST_FORCED (0: none)
S_LIMITED = 22        # steps on which a free boom's command was limited to its strength (qp)
S_LIMITED_FIRST = 23  # first such step (-1: none)
S_STOPS = 24          # held body (frozen stage): times a moving body was stopped in one step
S_STOP_MAX_STEP = 25  # step of the largest momentum so removed (-1: none)
S_UNBAL_F_STEP = 26   # step of the largest unbalanced force ignored while held (-1: none)
S_UNBAL_M_STEP = 27   # step of the largest unbalanced moment ignored while held (-1: none)
N_ISTATE = 28

# --- float run state: what the held body (sim.end_effector_stage = "frozen") violates ----------
F_MOMENTUM = 0        # N s: sum of |m v| removed by stopping the body
F_ANG_MOMENTUM = 1    # N m s: sum of |I omega| removed
F_MOMENTUM_MAX = 2    # N s: the largest single removal of |m v|
F_ANG_MOMENTUM_MAX = 3  # N m s: the largest single removal of |I omega|
F_UNBAL_FORCE = 4     # N: the largest |resultant force| on the held body, ignored
F_UNBAL_MOMENT = 5    # N m: the largest |resultant moment| on the held body, ignored
N_FSTATE = 6

#: Why a grip let go (and, for ``S_LOST_CAUSE``, why the stance was lost).
LOST_SLIP = 1         # its embedded cone was exceeded
LOST_FORCED = 2       # the scenario's forced failure
LOST_PLAN = 3         # the plan would move another boom while one has lost its grip
LOST_NAMES = {LOST_SLIP: "slip", LOST_FORCED: "forced", LOST_PLAN: "plan"}

STATUS_RUNNING = 0
STATUS_DONE = 1
STATUS_TIMEOUT = 2
STATUS_DIVERGED = 3
STATUS_BOOM_RANGE = 4
STATUS_GRIP_LOST = 5  # a second grip let go, or a boom had to move while another had none
STATUS_NAMES = {STATUS_RUNNING: "running", STATUS_DONE: "done", STATUS_TIMEOUT: "timeout",
                STATUS_DIVERGED: "diverged", STATUS_BOOM_RANGE: "boom_out_of_range",
                STATUS_GRIP_LOST: "grip_lost"}

# --- log columns --------------------------------------------------------------------------------
SCALAR_COLUMNS = ["t", "stage", "waypoint", "target", "body_x", "body_y", "body_phi",
                  "body_vx", "body_vy", "body_omega", "ref_x", "ref_y", "ref_phi",
                  "ee_boom", "ee_ref_x", "ee_ref_y", "released", "dist_status", "fos", "fos_boom",
                  "fos_mode"]
BOOM_FIELDS = ["b{i}", "theta{i}", "b_dot{i}", "theta_dot{i}", "force{i}", "torque{i}",
               "force_cmd{i}", "torque_cmd{i}", "tip{i}_x", "tip{i}_y", "attached{i}",
               "tension{i}", "lateral{i}", "grip_margin{i}", "fos{i}"]
L_BOOM0 = len(SCALAR_COLUMNS)
L_BOOM_STRIDE = len(BOOM_FIELDS)
(B_B, B_THETA, B_BDOT, B_THDOT, B_FORCE, B_TORQUE, B_FORCE_CMD, B_TORQUE_CMD, B_TIPX, B_TIPY,
 B_ATTACHED, B_TENSION, B_LATERAL, B_GRIP_MARGIN, B_FOS) = range(L_BOOM_STRIDE)
#: Scalar columns written by name in the kernel (the others are written in order).
C_RELEASED, C_DIST_STATUS, C_FOS, C_FOS_BOOM, C_FOS_MODE = (
    SCALAR_COLUMNS.index(c) for c in ("released", "dist_status", "fos", "fos_boom", "fos_mode"))
N_COLUMNS = L_BOOM0 + N_BOOMS * L_BOOM_STRIDE
COLUMNS = SCALAR_COLUMNS + [f.format(i=i) for i in range(N_BOOMS) for f in BOOM_FIELDS]
INT_COLUMNS = {"stage", "waypoint", "target", "ee_boom", "released", "dist_status", "fos_boom",
               "fos_mode"} | {f"attached{i}" for i in range(N_BOOMS)}


def empty_log(rows: int) -> np.ndarray:
    """An uninitialised log array of ``rows`` rows; the kernel writes every column of a row."""
    return np.empty((rows, N_COLUMNS))


# --- the trajectory file ------------------------------------------------------------------------
#: Integer type of each integer column in ``trajectory.parquet`` (every value fits: booms and
#: flags in int8, waypoints and targets within the scenario limits in int32).
INT_TYPES = {name: "int8" for name in INT_COLUMNS} | {"waypoint": "int32", "target": "int32"}
#: Float columns that change only when a target changes: dictionary-encoded in the file.
PIECEWISE_CONSTANT = ("ref_x", "ref_y", "ref_phi", "ee_ref_x", "ee_ref_y")
#: zstd level of ``trajectory.parquet`` (level 9 writes the default hallway in about 0.5 s).
ZSTD_LEVEL = 9


def write_trajectory(table, path) -> None:
    """Write a trajectory table to Parquet, losslessly and compactly.

    Every float column stays float64 (bit for bit what the kernel logged); the continuous ones
    are stored with the BYTE_STREAM_SPLIT encoding, which groups the bytes of equal
    significance so that zstd finds the redundancy of smooth signals, and the piecewise-constant
    ones (:data:`PIECEWISE_CONSTANT`) and every non-float column with a dictionary. On the default
    hallway this takes the file from 35 MB (plain zstd) to about 23 MB.

    Parameters
    ----------
    table : pyarrow.Table
        :meth:`reachbot.api.SimulationResult.table` (extra float columns, such as the MuJoCo
        plant's drift, are encoded like the continuous ones).
    path : str or pathlib.Path
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    # pyarrow would put a SIGINT handler of its own in place while it writes, and a signal that
    # lands then can end the process by the default action instead of reachbot's handlers
    # (reachbot.console): one line, the temporary folder removed, exit 130
    pa.enable_signal_handlers(False)
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    dictionary = [f.name for f in table.schema
                  if f.name in PIECEWISE_CONSTANT or not pa.types.is_floating(f.type)]
    pq.write_table(table, path, compression="zstd", compression_level=ZSTD_LEVEL,
                   use_dictionary=dictionary,
                   column_encoding={name: "BYTE_STREAM_SPLIT" for name in floats
                                    if name not in PIECEWISE_CONSTANT})
