"""3D scenarios: the schema, the checks before a run, and bad input (one line naming the field).

Each bad scenario below is a small edit of a valid one; the test checks that validation refuses
it with :class:`reachbot.errors.ScenarioError` naming the field the edit touched, and that the
command line turns it into one line and exit status 2 with nothing written.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from typer.testing import CliRunner

from reachbot.cli import app
from reachbot.errors import ScenarioError
from reachbot.scenario.loader import builtin_path, load_data, load_scenario, validate

MODULE = load_data("module")


def edited(base: dict, path: str, value) -> dict:
    """A deep copy of ``base`` with the dotted ``path`` set (``None`` deletes it)."""
    data = tomllib.loads(tomli_w.dumps(base))
    node = data
    parts = path.split(".")
    for p in parts[:-1]:
        node = node[int(p)] if p.isdigit() else node.setdefault(p, {})
    key = parts[-1]
    if value is None:
        node.pop(key, None)
    elif key.isdigit():
        node[int(key)] = value
    else:
        node[key] = value
    return data


def short_module(n_waypoints: int = 3) -> dict:
    data = tomllib.loads(tomli_w.dumps(MODULE))
    data["waypoint"] = data["waypoint"][:n_waypoints]
    return data


def test_builtin_3d_scenarios_resolve_to_dimension_3_and_round_trip():
    for name in ("module", "lava-tube"):
        sc = load_scenario(name)
        assert sc.dimension == 3
        dumped = sc.model_dump(mode="json", exclude_none=True)
        assert dumped["dimension"] == 3
        # the resolved scenario validates again to the same scenario
        assert validate(tomllib.loads(tomli_w.dumps(dumped))) == sc
        assert len(sc.robot.booms) == len(sc.start.grasp) == 4


def test_default_booms_sit_at_the_body_corners_and_point_out():
    sc = load_scenario("module")
    a, b = 0.5 * sc.robot.body_size[0], 0.5 * sc.robot.body_size[1]
    shoulders = np.array([bm.shoulder for bm in sc.robot.booms])
    assert np.allclose(shoulders, [[a, b, 0], [-a, b, 0], [-a, -b, 0], [a, -b, 0]])
    for bm in sc.robot.booms:
        assert np.dot(bm.direction, bm.shoulder) > 0


def test_planar_scenarios_are_not_touched():
    sc = load_scenario("hallway")
    assert sc.dimension == 2
    assert "dimension" not in sc.model_dump(mode="json")


BAD = [
    ("non-unit attitude", "start.attitude", [1.0, 0.1, 0.0, 0.0], "start.attitude", "unit"),
    ("attitude with NaN", "start.attitude", [math.nan, 0.0, 0.0, 0.0], "start.attitude",
     "finite"),
    ("anchor in the air", "world.anchors.0", [0.5, 0.0, 0.0], "world.anchors[0]", "surface"),
    ("negative mass", "robot.body_mass", -30.0, "robot.body_mass", "greater than 0"),
    ("unknown key", "robot.wheels", 4, "robot.wheels", "unknown key"),
    ("grasp for five booms", "start.grasp", [8, 7, 5, 10, 9], "start.grasp",
     "5 anchors for 4 booms"),
    ("grasp for three booms", "start.grasp", [8, 7, 5], "start.grasp", "one anchor per boom (4 to 16 booms), not 3"),
    ("missing boom", "waypoint.1.boom", 7, "waypoint[2].boom", "does not exist"),
    ("two booms on one anchor", "start.grasp", [8, 7, 5, 8], "start.grasp", "two booms"),
    ("move to a held anchor", "waypoint.1.anchor", 8, "waypoint[2].anchor", "held by boom 0"),
    ("missing anchor", "start.grasp", [8, 7, 5, 99], "start.grasp[3]", "does not exist"),
    ("boom out of reach", "start.body", [6.5, 0.0, 0.0], "start", "reach"),
    ("2D key in 3D", "world.walls", [[[0.0, 0.0], [1.0, 0.0]]], "world.walls", "2D key"),
    ("terrain and mesh", "world.mesh", "x.stl", "world.mesh", "one of them"),
    ("not an inertia", "robot.body_inertia", [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 5.0]],
     "robot.body_inertia", "principal moments"),
    ("elevation past the pole", "robot.booms.0.elevation", [-1.6, 1.0],
     "robot.booms[0].elevation", "within"),
    ("held body in 3D", "sim.end_effector_stage", "frozen", "sim", "coupled"),
    ("failure of a missing boom", "failure", {"boom": 4, "waypoint": 1}, "failure.boom",
     "boom 4 does not exist (the robot has 4"),
    ("failure of a negative boom", "failure", {"boom": -1, "waypoint": 1}, "failure.boom",
     "greater than or equal to 0"),
    ("failure in a missing waypoint", "failure", {"boom": 0, "waypoint": 9}, "failure.waypoint",
     "does not exist"),
    ("failure during a move", "failure", {"boom": 0, "waypoint": 2}, "failure.waypoint",
     "end-effector move"),
    ("negative failure delay", "failure", {"boom": 0, "waypoint": 1, "delay": -1.0},
     "failure.delay", "greater than or equal to 0"),
    ("negative detection delay", "controller.grip_loss_detection", -0.1,
     "controller.grip_loss_detection", "greater than or equal to 0"),
    ("unknown failure key", "failure", {"boom": 0, "waypoint": 1, "when": 2.0}, "failure.when",
     "unknown key"),
    # domain wording, not the validation library's
    ("attitude of 3 numbers", "start.attitude", [1.0, 0.0, 0.0], "start.attitude",
     "must be a unit quaternion [w, x, y, z] (scalar first): 4 numbers, not 3"),
    ("attitude in degrees", "waypoint.0.attitude", [0.0, 0.0, 90.0, 0.0], "waypoint[1].attitude",
     "components lie in [-1, 1] (got 90.0); a turn by the angle a (radians)"),
    ("attitude not a list", "start.attitude", 1.0, "start.attitude", "got float 1.0"),
    ("body of 2 numbers", "start.body", [0.0, 0.0], "start.body",
     "must be a point [x, y, z] (m): 3 numbers, not 2"),
    ("range of 3 numbers", "robot.booms.0.azimuth", [-1.0, 0.0, 1.0], "robot.booms[0].azimuth",
     "must be a range [low, high]: 2 numbers, not 3"),
    ("misspelt key", "robot.body_mas", 30.0, "robot.body_mas", "did you mean body_mass?"),
    ("misspelt start key", "start.atitude", [1.0, 0.0, 0.0, 0.0], "start.atitude",
     "did you mean attitude?"),
    ("region of 3 corners", "world.sample", {"count": 10, "region": [[0, 0, 0]] * 3},
     "world.sample.region", "must be a box [[x_min, y_min, z_min], [x_max, y_max, z_max]] (m): "
     "2 corners, not 3"),
    ("region upside down", "world.sample", {"count": 10, "region": [[1, -3, -3], [0, 3, 3]]},
     "world.sample.region", "each minimum at most its maximum"),
]


@pytest.mark.parametrize("name,path,value,field,reason", BAD, ids=[b[0] for b in BAD])
def test_bad_3d_scenarios_name_the_field(name, path, value, field, reason):
    data = short_module()
    if path.startswith("robot.booms"):
        data = edited(data, "robot.booms",
                      [b.model_dump(exclude_none=True)
                       for b in load_scenario("module").robot.booms])
    data = edited(data, path, value)
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field.startswith(field), (exc.value.field, str(exc.value))
    assert reason in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("drop,keep", [(("terrain",), ()), (("terrain", "gravity"), ()),
                                       (("terrain", "gravity"), ("sample",))])
def test_a_3d_world_without_terrain_names_what_it_lacks_not_walls(drop, keep):
    """A 3D file (3D keys, or anchors of three coordinates) that forgot its terrain is told so,
    never that it lacks world.walls, a key it could not have."""
    data = short_module()
    for key in drop:
        data["world"].pop(key, None)
    if "sample" in keep:
        data["world"].pop("anchors")
        data["world"]["sample"] = {"count": 10}
    data["start"].pop("attitude", None)
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "world", str(exc.value)
    assert "world.terrain" in exc.value.reason and "walls" not in exc.value.reason


def test_3d_key_in_a_2d_world_is_named():
    data = edited(load_data("hallway"), "start.attitude", [1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start.attitude" and "3D key" in str(exc.value)


def test_a_boom_through_the_terrain_is_refused(tmp_path):
    """The module with a plate across it at x = 2.8 m (a mesh file): boom 0, on the body at
    x = 2 m, holding anchor 12 at x = 3.5 m would pass through the plate."""
    import trimesh

    from reachbot.model.terrain import module

    plate = trimesh.creation.box(extents=(0.02, 3.0, 3.0))
    plate.apply_translation((2.8, 0.0, 0.0))
    mesh = trimesh.util.concatenate([module(diameter=4.2, length=8.0, resolution=0.5)
                                     .to_trimesh(), plate])
    mesh.export(tmp_path / "plate.stl")
    data = short_module()
    data["start"]["grasp"] = [12, 7, 5, 10]
    data["waypoint"] = [{"body": [2.0, 0.0, 0.0]}]
    del data["world"]["terrain"]
    data["world"]["mesh"] = str(tmp_path / "plate.stl")
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start" and "boom 0" in str(exc.value)
    assert "through the terrain" in str(exc.value)
    # without the plate the same stance is valid
    data["world"]["mesh"] = None
    del data["world"]["mesh"]
    data["world"]["terrain"] = {"kind": "module", "radius": 2.1, "length": 8.0,
                                "resolution": 0.5}
    validate(data)


def test_a_boom_swept_through_another_is_refused():
    """The module from its start stance: rear-left boom 1 reaching along its rail to anchor 12
    (x = 3.5 m) sweeps past front-left boom 0 on anchor 8 (x = 2.5 m) on the same rail. Sampled
    independently, the two lines come closer than the sections allow; the check names both booms
    and the field; the same boom to anchor 4 (behind it) is valid."""
    from reachbot.planning.waypoints import move_path, scenario_anchor_normals

    data = short_module()
    data["waypoint"] = [{"boom": 1, "anchor": 12}]
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "waypoint[1].anchor"
    assert "booms 0 and 1 would come within" in str(exc.value) and "\n" not in str(exc.value)
    validate(edited(data, "waypoint", [{"boom": 1, "anchor": 4}]))
    # independently: points along boom 0 and along boom 1 swept to points of its tip's path
    sc = load_scenario("module")
    need = 2.0 * sc.robot.boom.section().envelope_radius
    anchors = np.asarray(sc.world.anchors, float)
    sh = np.asarray(sc.start.body, float) + np.array([b.shoulder for b in sc.robot.booms], float)
    normals = scenario_anchor_normals(sc)
    corners = move_path(anchors[7], anchors[12], normals[7], normals[12], sc.planner.ee_lift)
    s = np.linspace(0.0, 1.0, 400)[:, None]
    path = np.vstack([a + s * (b - a) for a, b in zip(corners[:-1], corners[1:])])
    boom0 = sh[0] + s * (anchors[8] - sh[0])
    least = min(np.min(np.linalg.norm((sh[1] + s * (t - sh[1]))[:, None] - boom0[None], axis=-1))
                for t in path[::4])
    assert least < need


def test_lava_tube_too_heavy_cannot_hold_against_gravity():
    data = edited(load_data("lava-tube"), "robot.body_mass", 60.0)
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start" and "against gravity" in str(exc.value)


def test_end_effector_too_heavy_for_its_shoulder_under_gravity():
    data = edited(load_data("lava-tube"), "robot.end_effector_mass", 2.0)
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert "against gravity" in str(exc.value), str(exc.value)


def test_mesh_file_relative_to_the_scenario_and_missing_or_corrupt_mesh(tmp_path):
    from reachbot.model.terrain import module

    module(diameter=4.2, length=8.0, resolution=0.5).to_trimesh().export(tmp_path / "m.stl")
    data = short_module()
    del data["world"]["terrain"]
    data["world"]["mesh"] = "m.stl"
    (tmp_path / "s.toml").write_text(tomli_w.dumps(data))
    sc = load_scenario(tmp_path / "s.toml")
    assert Path(sc.world.mesh) == tmp_path / "m.stl"
    (tmp_path / "m.stl").write_bytes(b"solid nonsense\n\x00\x01garbage")
    from reachbot.scenario.spatial import _loaded_mesh

    _loaded_mesh.cache_clear()
    with pytest.raises(ScenarioError) as exc:
        load_scenario(tmp_path / "s.toml")
    assert exc.value.field == "world.mesh", str(exc.value)
    (tmp_path / "m.stl").unlink()
    _loaded_mesh.cache_clear()
    with pytest.raises(ScenarioError) as exc:
        load_scenario(tmp_path / "s.toml")
    assert "world.mesh" in str(exc.value)


@pytest.mark.parametrize("how, words", [
    ("a NUL in the path", "NUL character"), ("a FIFO", "is a FIFO"),
    ("a vertex at 1e308", "beyond 1e+06 m"), ("a folder", "is a directory"),
    ("a link to a device", "is a device")])
def test_every_mesh_file_problem_is_one_line_naming_world_mesh(tmp_path, how, words):
    import os
    import warnings

    data = short_module()
    del data["world"]["terrain"]
    name = {"a NUL in the path": "ro\x00om.obj"}.get(how, "room.obj")
    data["world"]["mesh"] = name
    room = tmp_path / "room.obj"
    if how == "a FIFO":
        os.mkfifo(room)
    elif how == "a folder":
        room.mkdir()
    elif how == "a link to a device":
        room.symlink_to("/dev/zero")
    else:
        room.write_text("v 0 0 0\nv 1e308 0 0\nv 0 1e308 0\nf 1 2 3\n")
    (tmp_path / "s.toml").write_text(tomli_w.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ScenarioError) as exc:
            load_scenario(tmp_path / "s.toml")
    assert exc.value.field == "world.mesh" and words in exc.value.reason, str(exc.value)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("path, value, words", [
    ("start.attitude", [0.5, 0.5, 0.5, 0.6], ["start.attitude"]),
    ("failure", {"boom": 7, "waypoint": 1, "delay": 1.0}, ["failure.boom", "boom 7 does not exist"]),
])
def test_cli_bad_3d_scenario_one_line_exit_2_nothing_written(tmp_path, path, value, words):
    data = edited(short_module(), path, value)
    (tmp_path / "bad.toml").write_text(tomli_w.dumps(data))
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(tmp_path / "bad.toml"), "--out", str(out)])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output
    assert all(w in lines[0] for w in words), lines[0]
    assert not out.exists()


def test_3d_grasp_failure_and_grip_release_are_accepted():
    data = edited(short_module(), "failure", {"boom": 3, "waypoint": 1, "delay": 2.5})
    data = edited(data, "sim.grip_release", True)
    data = edited(data, "controller.regrasp", False)
    data = edited(data, "controller.grip_loss_detection", 0.2)
    sc = validate(data)
    assert (sc.failure.boom, sc.failure.waypoint, sc.failure.delay) == (3, 1, 2.5)
    assert sc.sim.grip_release and not sc.controller.regrasp
    assert sc.controller.grip_loss_detection == 0.2


def test_builtin_files_exist():
    for name in ("module", "lava-tube"):
        assert builtin_path(name).is_file()


def test_3d_anchor_strength_resolves_like_the_plane():
    # listed anchors: one distribution copied to every anchor, or one row each; sampled anchors
    # draw their means (the positions stay those drawn without a strength model); a world
    # without a model dumps without the keys; bad combinations name the field
    from reachbot.scenario.schema import StrengthConfig, draw_strengths
    from reachbot.scenario.spatial import World3DConfig

    base = load_data("lava-tube")
    n = len(base["world"]["anchors"])
    sc = validate(edited(base, "world.strength", {"normal": [80.0, 6.0], "transverse": [40.0, 10.0]}))
    assert sc.world.anchor_strength == [[80.0, 6.0, 40.0, 10.0]] * n and sc.world.strength is None
    rows = [[50.0 + k, 2.0, 20.0, 5.0] for k in range(n)]
    assert validate(edited(base, "world.anchor_strength", rows)).world.anchor_strength == rows
    plain = validate(base).world.model_dump()
    assert "strength" not in plain and "anchor_strength" not in plain
    sampled = edited(edited(base, "world.anchors", None), "world.sample", {"count": 30, "seed": 4})
    world = sampled["world"]
    no_model = World3DConfig.model_validate(world)
    with_model = World3DConfig.model_validate({**world, "strength": {"normal": [60.0, 5.0]}})
    assert with_model.anchors == no_model.anchors and no_model.anchor_strength is None
    strength = StrengthConfig(normal=[60.0, 5.0])
    assert with_model.anchor_strength == draw_strengths(np.random.default_rng([4, 1]),
                                                        len(no_model.anchors), strength)
    assert with_model.anchor_strength == World3DConfig.model_validate(
        {**world, "strength": {"normal": [60.0, 5.0]}}).anchor_strength
    for data, field, reason in (
            (edited(base, "world.anchor_strength", rows[:5]), "world.anchor_strength", "5 rows for"),
            (edited(edited(base, "world.anchor_strength", rows), "world.strength", {}),
             "world.anchor_strength", "not both"),
            (edited(sampled, "world.anchor_strength", rows), "world.anchor_strength", "listed anchors"),
            (edited(base, "world.strength", {"normal": [float("nan"), 3.0]}), "world.strength.normal[0]",
             "finite")):
        with pytest.raises(ScenarioError) as exc:
            validate(data)
        assert exc.value.field == field and reason in str(exc.value), (field, str(exc.value))


def _sampled_module(grasp="auto", **sample):
    data = short_module(1)
    del data["world"]["anchors"]
    data["world"]["sample"] = {"count": 60, "seed": 3, **sample}
    data["start"]["grasp"] = grasp
    data["waypoint"] = [{"body": data["start"]["body"]}]
    return data


@pytest.mark.parametrize("seed", [3, 11])
def test_auto_grasp_takes_for_each_boom_the_nearest_free_anchor_it_reaches(seed):
    """Against a brute-force search with the kinematics' own joints_of: boom by boom, no free
    anchor nearer to the shoulder is within the joint ranges and clear of the terrain."""
    from reachbot.model import se3
    from reachbot.model.mesh import segments_hit
    from reachbot.model.rotations import quat_to_matrix
    from reachbot.model.spatial import shoulder_frame
    from reachbot.scenario.spatial import ANCHOR_TOLERANCE

    sc = validate(_sampled_module(**{"seed": seed}))
    grasp = list(sc.start.grasp)
    assert len(set(grasp)) == len(grasp) == sc.n_booms
    p, R = np.asarray(sc.start.body), quat_to_matrix(np.asarray(sc.start.attitude))
    anchors = np.asarray(sc.world.anchors)
    accel = sc.world.surface().accel

    def reaches(b, k):
        A = shoulder_frame(b.direction, b.up if b.up is not None else (0, 0, 1))
        q = se3.joints_of(p, R, b.shoulder, A, anchors[k])
        ok = all(lo - 1e-9 <= v <= hi + 1e-9
                 for v, (lo, hi) in zip(q, (b.azimuth, b.elevation, b.length)))
        s = p + R @ np.asarray(b.shoulder)
        return ok and segments_hit(s[None], anchors[k][None].copy(), *accel,
                                   ANCHOR_TOLERANCE)[0] < 0, q[2]

    for i, b in enumerate(sc.robot.booms):
        ok, length = reaches(b, grasp[i])
        assert ok
        for k in range(len(anchors)):
            if k not in grasp[:i] and k != grasp[i]:
                other_ok, other_length = reaches(b, k)
                assert not (other_ok and other_length < length - 1e-12), (i, k)
    # the resolved scenario lists the indices, and reads back as the same scenario
    again = validate(sc.model_dump(mode="python", exclude_none=True))
    assert list(again.start.grasp) == grasp


def test_auto_grasp_says_why_a_boom_reaches_no_anchor():
    data = _sampled_module(**{"count": 6, "region": [[6, -3, -3], [8, 3, 3]]})
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start.grasp"
    assert '"auto": boom' in exc.value.reason and "reaches no free anchor" in exc.value.reason
    assert "outside [" in exc.value.reason or "taken" in exc.value.reason


@pytest.mark.parametrize("grasp,words", [("autox", 'or "auto" (got str'), (5, "(got int 5)"),
                                         ([1, 2, 3], "one anchor per boom")])
def test_a_malformed_grasp_is_named_in_words(grasp, words):
    data = short_module()
    data["start"]["grasp"] = grasp
    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.field == "start.grasp" and words in exc.value.reason, str(exc.value)
