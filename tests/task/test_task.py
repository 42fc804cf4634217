"""``reachbot task``: the chosen stance against an independent linear program written here (the
robot's statics rebuilt from the scenario: joints by inverse kinematics, Jacobians by finite
differences, the grips' cones and the booms' limits), the start stance and random valid
stances; the tension planner's forces against equilibrium, limits and cones, and its objective
against the least-norm forces'; the Monte Carlo's reproducibility; the command's files and
refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_helpers import reachbot_cli
from scipy.optimize import linprog

from reachbot.scenario.loader import load_scenario, validate

STRENGTH = {"world.strength": {}}


class Statics:
    """The robot of a scenario at its start pose, written from the scenario alone."""

    def __init__(self, sc, pose=None):
        self.sc = sc
        self.dim = d = sc.dimension
        r = sc.robot
        if d == 3:
            from reachbot.model.rotations import quat_to_matrix
            from reachbot.simulation.model import robot_arrays

            a = robot_arrays(r)
            self.sh_b, self.axes = a["shoulders"], a["axes"]
            self.limits, self.ranges = a["limits"], a["ranges"]
            self.pose = np.concatenate([sc.start.body, sc.start.attitude]) if pose is None \
                else np.asarray(pose, float)
            self.R = np.asarray(quat_to_matrix(self.pose[3:]), float).reshape(3, 3)
            self.g = np.asarray(sc.world.gravity, float)
        else:
            self.sh_b = np.asarray(r.shoulders(), float)
            m = len(self.sh_b)
            self.axes = np.tile(np.eye(2), (m, 1, 1))
            self.limits = np.tile([r.revolute_torque_limit, r.prismatic_force_limit], (m, 1))
            self.ranges = np.tile([[-10.0, 10.0], [r.boom_min_length, r.boom_max_length]],
                                  (m, 1, 1))
            self.pose = np.asarray(sc.start.body, float) if pose is None else np.asarray(pose)
            c, s = math.cos(self.pose[2]), math.sin(self.pose[2])
            self.R = np.array([[c, -s], [s, c]])
            self.g = np.zeros(2)
        self.c = self.pose[:d]
        self.sh = self.c + self.sh_b @ self.R.T
        self.anchors = np.asarray(sc.world.anchors, float).reshape(-1, d)
        from reachbot.planning.waypoints import scenario_anchor_normals

        self.normals = scenario_anchor_normals(sc)
        self.mass = r.body_mass + len(self.sh_b) * r.end_effector_mass
        self.me = r.end_effector_mass
        self.mu, self.adh = r.gripper.mu, r.gripper.adhesion
        self.section = r.boom.section()

    def joints(self, i, p):
        local = self.axes[i].T @ self.R.T @ (p - self.sh[i])
        b = float(np.linalg.norm(local))
        if self.dim == 2:
            return np.array([math.atan2(local[1], local[0]), b])
        return np.array([math.atan2(local[1], local[0]), math.asin(local[2] / b), b])

    def tip(self, i, q):
        if self.dim == 2:
            u = np.array([math.cos(q[0]), math.sin(q[0])])
        else:
            u = np.array([math.cos(q[0]) * math.cos(q[1]), math.sin(q[0]) * math.cos(q[1]),
                          math.sin(q[1])])
        return self.sh[i] + self.R @ self.axes[i] @ (q[-1] * u)

    def reaches(self, i, p) -> bool:
        q = self.joints(i, p)
        return bool(np.all(q >= self.ranges[i, :, 0] - 1e-9)
                    and np.all(q <= self.ranges[i, :, 1] + 1e-9))

    def jacobian(self, i, q, h=1e-6):
        return np.column_stack([(self.tip(i, q + h * e) - self.tip(i, q - h * e)) / (2 * h)
                                for e in np.eye(len(q))])

    def cone(self, n):
        """Faces ``a . x <= rhs`` of the rock's force ``x`` on a tip: the planar cone, or the
        8-face pyramid inscribed in the circular one (tangents from the axis of least |n_k|)."""
        if self.dim == 2:
            t = np.array([-n[1], n[0]])
            return [(t - self.mu * n, self.mu * self.adh), (-t - self.mu * n, self.mu * self.adh)]
        k = int(np.argmin(np.abs(n)))
        e1 = np.cross(n, np.eye(3)[k])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        mu = self.mu * math.cos(math.pi / 8)
        out = []
        for j in range(8):
            a = 2 * math.pi * j / 8
            d = math.cos(a) * e1 + math.sin(a) * e2
            out.append((d - mu * n, mu * self.adh))
        return out

    def moment(self, r):
        if self.dim == 2:
            return np.array([[-r[1], r[0]]])
        return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])

    def rows(self, grasp, wrench, point):
        """``A z = b`` and ``G z <= h`` over ``z = (x_0..x_{m-1}, s)``: ``x_i`` the rock's force
        on tip ``i``, the robot applying ``s wrench`` at ``point``."""
        d, m = self.dim, len(grasp)
        nm = 1 if d == 2 else 3
        tips = self.anchors[list(grasp)]
        A = np.zeros((d + nm, d * m + 1))
        b = np.zeros(d + nm)
        for i in range(m):
            A[:d, d * i:d * i + d] = np.eye(d)
            A[d:, d * i:d * i + d] = self.moment(tips[i] - self.c)
        f = np.asarray(wrench[:d], float)
        A[:d, -1] = -f
        A[d:, -1] = -(self.moment(np.asarray(point) - self.c) @ f + np.asarray(wrench[d:]))
        b[:d] = -self.mass * self.g
        grav = np.zeros(nm)
        for p in tips:
            grav += self.moment(p - self.c) @ (self.me * self.g)
        b[d:] = -grav
        G, h = [], []
        for i, a in enumerate(grasp):
            q = self.joints(i, tips[i])
            J = self.jacobian(i, q)
            blk = np.zeros((d, d * m + 1))
            blk[:, d * i:d * i + d] = -np.eye(d)        # w = -x
            E = J.T @ blk                                # efforts = J^T (w - m_e g)
            e0 = -J.T @ (self.me * self.g)
            for j in range(d):
                G += [E[j], -E[j]]
                h += [self.limits[i, j] - e0[j], self.limits[i, j] + e0[j]]
            G.append(E[-1])
            h.append(float(self.section.euler_load(q[-1])) - e0[-1])
            for face, rhs in self.cone(self.normals[a]):
                row = np.zeros(d * m + 1)
                row[d * i:d * i + d] = face
                G.append(row)
                h.append(rhs)
        return A, b, np.array(G), np.array(h)

    def capacity(self, grasp, wrench, point) -> float:
        A, b, G, h = self.rows(grasp, wrench, point)
        n = A.shape[1]
        c = np.zeros(n)
        c[-1] = -1.0
        res = linprog(c, A_ub=G, b_ub=h, A_eq=A, b_eq=b,
                      bounds=[(None, None)] * (n - 1) + [(0, 1e5)], method="highs")
        return -math.inf if res.status == 2 else float(res.x[-1])

    def least(self, grasp, directions, point) -> float:
        return min(self.capacity(grasp, w, point) for w in directions)


def stance_data(sc, grasp):
    data = sc.model_dump(mode="json")
    data["start"]["grasp"] = list(grasp)
    wp = {"body": data["start"]["body"]}
    if sc.dimension == 3:
        wp["attitude"] = data["start"]["attitude"]
    data["waypoint"] = [wp]
    data.pop("failure", None)
    return data


def passes_check(sc, grasp) -> bool:
    """The scenario check (the loader's validation) of the stance at the start pose."""
    from reachbot.errors import ScenarioError

    try:
        validate(stance_data(sc, grasp))
    except ScenarioError:
        return False
    return True


def random_valid(sc, st, n, seed):
    """``n`` random distinct stances within reach that hold the body (the package's validity:
    the scenario check and, in the plane, the planner's pose check); ``n`` None: every one."""
    import itertools

    from reachbot.task.search import stance_problem

    rng = np.random.default_rng(seed)
    m = len(st.sh_b)
    cols = [[a for a in range(len(st.anchors)) if st.reaches(i, st.anchors[a])]
            for i in range(m)]
    if n is None:
        return [g for g in itertools.product(*cols)
                if len(set(g)) == m and stance_problem(sc, g, st.pose) is None]
    out, seen = [], set()
    for _ in range(50 * n):
        g = tuple(int(rng.choice(c)) for c in cols)
        if len(set(g)) < m or g in seen:
            continue
        seen.add(g)
        if stance_problem(sc, g, st.pose) is None:
            out.append(g)
            if len(out) == n:
                break
    return out


@pytest.fixture(scope="module")
def lava():
    """The lava tube (with the default grip strength model) and its task at (5, 1, 0)."""
    import reachbot

    sc = load_scenario("lava-tube", **STRENGTH)
    return sc, reachbot.task(sc, point=(5.0, 1.0, 0.0), directions=8, samples=5)


def _check_against_random(sc, res, point, n_random):
    st = Statics(sc)
    chosen = tuple(res.stances["chosen"].anchors)
    assert passes_check(sc, chosen)
    dirs = res.directions
    p = np.asarray(point, float)
    mine = st.least(chosen, dirs, p)
    # the package's value is the independent program's
    assert mine == pytest.approx(res.stances["chosen"].value, rel=1e-5, abs=1e-6)
    start = tuple(sc.start.grasp)
    assert mine >= st.least(start, dirs, p) - 1e-6
    others = random_valid(sc, st, n_random, 1)
    assert len(others) == n_random or (n_random is None and len(others) > 10)
    for g in others:
        assert mine >= st.least(g, dirs, p) - 1e-6 * max(1.0, mine), g
    return res


def test_the_hallway_choice_beats_the_start_and_every_valid_stance():
    import reachbot

    # 360 stances within reach, of which few hold (the booms must not cross): all of them
    sc = load_scenario("hallway")
    res = reachbot.task(sc, point=(3.0, 1.0), directions=8, samples=5)
    _check_against_random(sc, res, (3.0, 1.0), None)


def test_the_lava_tube_choice_beats_the_start_and_200_random_valid_stances(lava):
    sc, res = lava
    _check_against_random(sc, res, (5.0, 1.0, 0.0), 200)
    assert res.search.gap == 0.0 and res.search.nodes <= res.search.candidates


def test_the_planned_forces_hold_the_task_within_limits_and_cones_and_beat_least_norm(lava):
    from reachbot.task.tension import least_norm, plan_tensions

    point = np.array([5.0, 1.0, 0.0])
    sc, res = lava
    st = Statics(sc)
    lp = res.stances["chosen"].lp
    grasp = list(res.stances["chosen"].anchors)
    strength = np.asarray(sc.world.anchor_strength, float)[grasp]
    rng = np.random.default_rng(3)
    for _ in range(6):
        v = rng.standard_normal(3)
        w = np.concatenate([0.5 * res.stances["chosen"].value * v / np.linalg.norm(v),
                            np.zeros(3)])
        plan = plan_tensions(lp, w, point, strength)
        base = least_norm(lp, w, point, strength)
        assert plan.feasible and base.feasible
        # the independent rows with s = 1: equilibrium, efforts, Euler loads and cones
        A, b, G, h = st.rows(grasp, w, point)
        z = np.concatenate([-plan.forces.reshape(-1), [1.0]])
        assert np.allclose(A @ z, b, atol=1e-6)
        assert np.all(G @ z <= h + 1e-6)
        assert plan.gap <= 1e-6
        assert plan.log_bound >= base.log_bound - 1e-6
        assert 0.0 <= plan.probability <= 1.0


def test_the_monte_carlo_is_reproducible_and_its_counts_are_consistent():
    import reachbot

    # tasks up to 8 N of a robot of 5 N booms: some cannot be given, some grips fail
    kw = dict(point="3,1", directions=8, samples=25, seed=4, magnitude=8.0,
              **{"world.strength": {"normal": [6.0, 2.0], "transverse": [4.0, 1.0]}})
    a = reachbot.task("hallway", **kw).summary()
    b = reachbot.task("hallway", **kw).summary()
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    for s in a["monte_carlo"]["stances"].values():
        assert s["samples"] == 25
        assert s["successes"] <= s["feasible"] <= s["samples"]
        lo, hi = s["ci95"]
        assert lo <= s["probability"] <= hi
    c = reachbot.task("hallway", **{**kw, "seed": 5}).summary()
    assert c["monte_carlo"]["stances"] != a["monte_carlo"]["stances"]


def test_wrench_files_toml_and_csv(tmp_path):
    from reachbot.errors import InputError
    from reachbot.task.capacity import read_wrenches

    (tmp_path / "w.toml").write_text("wrenches = [[1, 0], [0, 2], [0, 0, 3]]\n")
    w = read_wrenches(tmp_path / "w.toml", 2)
    assert w.shape == (3, 3) and np.allclose(np.linalg.norm(w, axis=1), 1.0)
    assert np.allclose(w[2], [0, 0, 1])
    (tmp_path / "w.csv").write_text("# task\nfx,fy,fz\n1,0,0\n0,0,-2\n")
    w = read_wrenches(tmp_path / "w.csv", 3)
    assert w.shape == (2, 6) and np.allclose(w[1], [0, 0, -1, 0, 0, 0])
    (tmp_path / "bad.csv").write_text("1,0\n0,0\n")
    with pytest.raises(InputError, match="zero"):
        read_wrenches(tmp_path / "bad.csv", 2)


def test_the_command_writes_its_folder(tmp_path):
    out = tmp_path / "t"
    wr = tmp_path / "w.csv"
    wr.write_text("1,0\n0,1\n-1,0\n0,-1\n")
    proc = reachbot_cli("task", "hallway", "--point", "3,1", "--wrenches", wr, "--samples",
                        "20", "-o", out)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "task.json").read_text())
    assert (out / "task.png").read_bytes()[:4] == b"\x89PNG"
    assert len(data["directions"]) == 4
    s = data["stances"]
    assert s["chosen"]["holds"] and s["chosen"]["least_task_wrench"] >= \
        s["start"]["least_task_wrench"] - 1e-9
    assert data["search"]["gap_N"] == 0.0
    assert data["monte_carlo"]["stances"]["chosen"]["samples"] == 20


@pytest.mark.parametrize("args, field", [
    (("hallway", "--point", "30,1"), "--point"),
    (("hallway", "--point", "nan,1"), "--point"),
    (("hallway", "--point", "1,2,3"), "--point"),
    (("nowhere-such", "--point", "1,1"), "scenario"),
    (("lava-tube", "--point", "5,0,9"), "--point"),
    (("hallway", "--point", "3,1", "--directions", "1"), "--directions"),
    (("hallway", "--point", "3,1", "--samples", "0"), "--samples"),
])
def test_bad_input_is_refused_in_one_line(tmp_path, args, field):
    from cli_helpers import invoke, one_line_error

    from reachbot.cli import app

    out = tmp_path / "t"
    result = invoke(app, "task", *args, "-o", out)
    assert result.exit_code == 2
    assert field in one_line_error(result)
    assert not out.exists()


@pytest.mark.parametrize("name, text", [("w.toml", "wrenches = [1\n"),
                                        ("w.toml", "wrenches = [[1, 2, 3, 4]]\n"),
                                        ("w.csv", "1,nan\n"), ("missing.csv", None)])
def test_a_bad_wrench_file_is_refused_in_one_line(tmp_path, name, text):
    from cli_helpers import invoke, one_line_error

    from reachbot.cli import app

    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    out = tmp_path / "t"
    result = invoke(app, "task", "hallway", "--point", "3,1", "--wrenches", path, "-o", out)
    assert result.exit_code == 2
    assert one_line_error(result).startswith("error: --wrenches:")
    assert not out.exists()


def test_no_holding_stance_is_refused():
    from reachbot.errors import InputError
    import reachbot

    # a body far from the anchors: no boom reaches any
    with pytest.raises(InputError, match="holds the body"):
        reachbot.task("hallway", point="3,1", body="11,2", samples=5)


def test_the_search_bound_is_never_below_a_stance_capacity(lava):
    """Weak duality: the bound of any multipliers is at least every stance's capacity."""
    from reachbot.task.capacity import capacity, stance_lp, task_column
    from reachbot.task.search import PairTable, candidate_table

    sc, res = lava
    from reachbot.compare.arm import reachbot_robot
    from reachbot.planning.waypoints import scenario_anchor_normals

    rb = reachbot_robot(sc)
    anchors = np.asarray(sc.world.anchors, float)
    normals = scenario_anchor_normals(sc)
    pose, point = res.pose, res.point
    ok = candidate_table(rb, pose, anchors)
    gr, se = sc.robot.gripper.gripper(), sc.robot.boom.section()
    table = PairTable(rb, pose, anchors, normals, ok, gr, se)
    rng = np.random.default_rng(2)
    chosen = res.stances["chosen"].lp
    cols = [np.flatnonzero(ok[:, i]) for i in range(4)]
    for d in res.directions[:4]:
        _, y = capacity(chosen, d, point, duals=True)
        col = task_column(pose, d, point, 3)
        for sign in (1.0, -1.0):
            yy = sign * y
            den = float(yy @ col)
            if den <= 1e-12:
                continue
            S = table.scores(yy, len(anchors))
            for _ in range(15):
                g = [int(rng.choice(c)) for c in cols]
                lp = stance_lp(rb, pose, anchors[g], normals[g], g, gr, se)
                v = capacity(lp, d, point)
                bound = (float(yy @ table.b0) + sum(S[i, a] for i, a in enumerate(g))) / den
                assert bound >= v - 1e-6 * max(1.0, abs(v)), (g, bound, v)


@pytest.mark.slow
def test_the_lava_tube_search_equals_the_exhaustive_one():
    from reachbot.compare.arm import reachbot_robot
    from reachbot.planning.waypoints import scenario_anchor_normals
    from reachbot.task.capacity import least_wrench, stance_lp, task_directions
    from reachbot.task.search import assignments, best_stance, candidate_table, stance_problem

    sc = load_scenario("lava-tube")
    rb = reachbot_robot(sc)
    st = Statics(sc)
    anchors = np.asarray(sc.world.anchors, float)
    normals = scenario_anchor_normals(sc)
    dirs = task_directions(3, 6)
    gr, se = sc.robot.gripper.gripper(), sc.robot.boom.section()
    cands = assignments(candidate_table(rb, st.pose, anchors))
    for point in ([4.0, 0.0, 0.0], [3.0, -2.0, -1.0]):
        found = best_stance(rb, sc, st.pose, dirs, point, start=tuple(sc.start.grasp))
        best = -math.inf
        for g in cands:
            lp = stance_lp(rb, st.pose, anchors[list(g)], normals[list(g)], g, gr, se)
            v, _, full = least_wrench(lp, dirs, point, stop_below=best)
            if full and v > best and stance_problem(sc, g, st.pose) is None:
                best = v
        assert found.best.value == pytest.approx(best, rel=1e-7)
