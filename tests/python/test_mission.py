# SPDX-License-Identifier: BSD-3-Clause
"""Documentation missions: the camera's sampling distance, objects of interest, viewpoints on
the map, the refusals before takeoff, the plan's checks, a flown mission's record, the spec and
the `dronument mission` commands."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from dronument.control.references import check_reference
from dronument.map.localization_map import octree_of
from dronument.mission import (
    CameraModel,
    FlightSettings,
    Mission,
    PlanError,
    Requirement,
    Technique,
    church_objects,
    cylindrical,
    default_spec_path,
    evaluate,
    load_spec,
    mission_from_spec,
    planar,
    write_record,
)
from dronument.mission.camera import look_angles, project
from dronument.mission.coverage import MapOcclusion, WorldOcclusion, observe, pair_overlap
from dronument.mission.free_space import FreeSpace
from dronument.mission.navigator import MissionFlight
from dronument.mission.viewpoints import ViewpointPlanner


@pytest.fixture(scope="module")
def church_mission() -> Mission:
    return Mission.in_church()


def test_sampling_distance_follows_the_pinhole_and_the_incidence():
    cam = CameraModel()  # 23.5 mm / 6000 px behind 24 mm: 0.163 mm/px per metre
    assert cam.gsd_mm_per_px(1.0) == pytest.approx(23.5 / 6000 / 24 * 1000)
    assert cam.gsd_mm_per_px(3.0, math.radians(60)) == pytest.approx(2 * cam.gsd_mm_per_px(3.0))
    d = cam.max_distance_m(1.0, math.radians(30))
    assert cam.gsd_mm_per_px(d, math.radians(30)) == pytest.approx(1.0)
    w, h = cam.footprint_m(2.4)
    assert w == pytest.approx(2.35) and h == pytest.approx(1.56)
    assert math.degrees(cam.hfov_rad) == pytest.approx(52.2, abs=0.1)


def test_the_optical_axis_projects_to_the_image_centre():
    cam = CameraModel()
    for direction in ([1, 0, 0], [0.3, -0.5, 0.8], [0, 0, 1], [0.2, 0.1, -0.9]):
        yaw, pitch = look_angles(direction)
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        u, v, depth = project(cam, np.zeros(3), yaw, pitch, (2.0 * d)[None])
        assert u[0] == pytest.approx(3000) and v[0] == pytest.approx(2000)
        assert depth[0] == pytest.approx(2.0)
    # Image up is world up for a level camera: a point above the axis has a smaller v.
    u, v, _ = project(cam, np.zeros(3), 0.0, 0.0, np.array([[3.0, 0.0, 0.5]]))
    assert v[0] < 2000


def test_objects_are_sampled_with_their_area_and_normals():
    wall = planar("plaque", [0, 0, 2], [-1, 0, 0], 1.2, 0.8, spacing_m=0.05)
    assert len(wall.p_map) == 24 * 16 and wall.area_m2 == pytest.approx(0.96)
    assert np.allclose(wall.n_map, [-1, 0, 0]) and np.allclose(wall.p_map[:, 0], 0)
    assert wall.size_m == pytest.approx((1.2, 0.8))
    vault = cylindrical("v", [0, 0, 10], [1, 0, 0], 5.0, (0, 2), (-30, 30), [0, 0, 1], inward=True)
    r = np.linalg.norm(vault.p_map[:, 1:] - [0, 10], axis=1)
    assert np.allclose(r, 5.0)
    assert (vault.n_map[:, 2] < 0).all()  # inward: towards the axis, downwards at the crown
    assert vault.area_m2 == pytest.approx(2 * 5.0 * math.radians(60))
    for bad in (
        lambda: planar("x", [0, 0, 0], [0, 0, 0], 1, 1),
        lambda: planar("x", [0, 0, 0], [1, 0, 0], -1, 1),
        lambda: planar("", [0, 0, 0], [1, 0, 0], 1, 1),
        lambda: cylindrical("x", [0, 0, 0], [0, 0, 1], 1, (1, 0), (0, 90), [1, 0, 0]),
        lambda: planar("x", [np.nan, 0, 0], [1, 0, 0], 1, 1),
    ):
        with pytest.raises(ValueError):
            bad()


def test_the_church_names_a_default_set_on_its_surfaces(church_mission):
    objects = church_objects(church_mission.world)
    names = [o.name for o in objects]
    assert len(names) >= 10 and len(set(names)) == len(names)
    for name in ("vault fresco west", "retable", "organ", "capital north x10", "pulpit"):
        assert name in names
    frescoes = [o for o in objects if o.name.startswith("vault fresco")]
    assert min(o.p_map[:, 2].min() for o in frescoes) >= 12.0
    assert max(o.p_map[:, 2].max() for o in frescoes) <= 15.0 + 1e-9
    # Each element lies on the world's surface: a short ray back along its normal hits.
    world = church_mission.world
    for o in objects:
        k = np.arange(0, len(o.p_map), 37)
        hits = world.cast_rays(o.p_map[k] + 0.05 * o.n_map[k], -o.n_map[k], 0.2)
        assert np.mean(hits.range_m < 0.08) > 0.95, o.name
    with pytest.raises(ValueError, match="no objects"):
        church_objects(world, names=["the font"])


def test_requirements_are_checked():
    assert Requirement(Technique.PHOTOGRAMMETRY).overlap_fraction == 0.6
    assert Requirement("reconstruction").overlap_fraction == 0.7
    for kwargs in (
        {"gsd_mm_per_px": 0},
        {"max_incidence_deg": 95},
        {"overlap": 1.0},
        {"standoff_m": -1},
        {"technique": "painting"},
    ):
        with pytest.raises(ValueError):
            Requirement(**kwargs)


def test_viewpoints_document_the_retable_from_known_free_space(church_mission):
    octree = octree_of(church_mission.lmap)
    free = FreeSpace(octree, 0.9, 20.0)
    planner = ViewpointPlanner(CameraModel(), free, octree)
    retable = church_mission.catalogue["retable"]
    req = Requirement(Technique.PHOTOGRAMMETRY)
    views = planner.plan(retable, req)
    assert 4 <= len(views) <= 30
    covered = np.zeros(len(retable.p_map), bool)
    for v in views:
        assert free.clear(v.p_body_map[None])[0]
        assert CameraModel().pitch_ok(v.pitch_rad)
        seen = observe(
            CameraModel(), v.p_cam_map, v.yaw_rad, v.pitch_rad, retable, req, MapOcclusion(octree)
        )
        # Planned within margins: what it counts, the request grants; nearer its limits not.
        assert not (v.documents & ~seen.valid).any()
        assert (seen.gsd_mm_per_px[v.documents] <= 0.97 + 1e-9).all()
        assert (seen.incidence_deg[v.documents] <= 28.0 + 1e-9).all()
        covered |= v.documents
    assert covered.mean() >= 0.99
    # The same shots judged on the world's truth document about as much.
    truth = np.zeros_like(covered)
    for v in views:
        truth |= observe(
            CameraModel(),
            v.p_cam_map,
            v.yaw_rad,
            v.pitch_rad,
            retable,
            req,
            WorldOcclusion(church_mission.world),
        ).valid
    assert truth.mean() >= 0.97


def _mission(church_mission: Mission, **changes) -> Mission:
    m = Mission(
        church_mission.lmap,
        church_mission.home_floor_map,
        list(church_mission.catalogue.values()),
        church_mission.world,
        **changes,
    )
    return m.takeoff()


def test_out_of_reach_objects_and_impossible_sampling_are_refused_before_takeoff(
    church_mission, monkeypatch
):
    import dronument.mission.navigator as navigator

    def no_flight(*args, **kwargs):
        raise AssertionError("a refused plan must not fly")

    monkeypatch.setattr(navigator.MissionFlight, "__init__", no_flight)
    # Enclosed: the statue in the north aisle stands where the survey left the aisle unknown.
    with pytest.raises(PlanError, match="statue 1.*out of reach"):
        _mission(church_mission).document("statue 1", technique="reconstruction").land().fly()
    # Too high: the vault frescoes above a height limit of 8 m.
    low = FlightSettings(max_height_m=8.0)
    with pytest.raises(PlanError, match="vault fresco centre.*out of reach"):
        _mission(church_mission, flight=low).document("vault fresco centre").land().fly()
    # Not in the map: a plaque outside the church.
    ghost = planar("ghost", [60.0, 0.0, 3.0], [-1, 0, 0], 1.0, 1.0)
    with pytest.raises(PlanError, match="not in the map"):
        _mission(church_mission).document(ghost).land().fly()
    # Facing into the wall: the map has no surface where its normal says it is.
    inside = planar("inside", [33.75, 0.0, 3.0], [-1, 0, 0], 1.0, 1.0)
    inside = type(inside)(
        inside.name,
        inside.kind,
        inside.p_map + [0.6, 0, 0],
        inside.n_map,
        inside.uv_m,
        inside.area_m2,
        inside.outline_map,
        inside.spacing_m,
    )
    with pytest.raises(PlanError, match="not in the map"):
        _mission(church_mission).document(inside).land().fly()
    # Impossible sampling distance: 0.05 mm/px needs the lens within 0.3 m of the retable.
    with pytest.raises(PlanError, match="0.05 mm/px needs the camera within"):
        _mission(church_mission).document("retable", gsd_mm_per_px=0.05).land().fly()
    with pytest.raises(ValueError, match="unknown object"):
        _mission(church_mission).document("the holy grail")
    with pytest.raises(PlanError, match="at least one object"):
        _mission(church_mission).land().plan()


def test_the_default_plan_passes_its_checks(church_mission):
    spec = load_spec(default_spec_path())
    mission = mission_from_spec(spec)
    plan = mission.plan()
    assert len(plan.objects) >= 10 and plan.planning_s < 30.0
    assert len(plan.sorties) >= 2  # the default mission is longer than one battery
    for reference in plan.references:
        check_reference(reference, octree_of(mission.lmap))
        assert reference.duration_s <= plan.settings.max_sortie_s * 1.1
    limit = math.radians(plan.settings.max_elevation_deg) + 1e-6
    for leg in plan.legs:
        assert plan.free_space.clear(leg.waypoints_map[1:-1]).all()
        segments = list(zip(leg.waypoints_map[:-1], leg.waypoints_map[1:]))
        for k, (a, b) in enumerate(segments):
            d = b - a
            if k in (0, len(segments) - 1) and np.linalg.norm(d) < 0.35:
                continue  # the hop from a viewpoint onto the planning grid (within a cell)
            assert math.atan2(abs(d[2]), math.hypot(d[0], d[1])) <= limit
    assert plan.lower_bound_s < plan.planned_duration_s
    assert sum(len(legs) for legs in plan.sorties) == len(plan.legs)
    assert all(legs[-1].shot is None for legs in plan.sorties)
    assert plan.shot_count == sum(len(v) for v in plan.viewpoints.values())
    # Every image ties into another by the technique's overlap, most by its margin more.
    for name, views in plan.viewpoints.items():
        shares = pair_overlap([v.documents for v in views])
        required = plan.requirements[name].overlap_fraction
        assert shares.min() >= required, name
        assert np.mean(shares >= required + 0.1) >= 0.8, name
    # The heading turns into the flight direction: while moving, the reference looks along.
    for ref in plan.references:
        speed = np.linalg.norm(ref.v_world[:, :2], axis=1)
        moving = speed > 0.3
        along = np.arctan2(ref.v_world[moving, 1], ref.v_world[moving, 0])
        off = np.abs(np.remainder(ref.yaw_rad[moving] - along + np.pi, 2 * np.pi) - np.pi)
        assert np.degrees(off).max() < 1.0


def test_a_flown_mission_documents_the_retable_and_writes_the_record(church_mission, tmp_path):
    mission = _mission(church_mission).document("retable").land()
    run = mission.fly(seed=1, people=2)
    assert run.aborted is None and not run.collided
    assert run.landed and len(run.results) == 1
    assert len(run.shots) == run.plan.shot_count and all(s.settled for s in run.shots)
    assert run.unseen_entries == 0
    summary = write_record(tmp_path, run, church_mission.world)
    obj = summary["objects"][0]
    assert obj["coverage"] >= 0.95
    assert obj["gsd_mm_per_px"] <= 1.0 and obj["max_incidence_deg"] <= 30.0
    assert obj["overlap_min"] >= 0.6
    assert summary["collisions"] == 0 and summary["unseen_space_entries"] == 0
    assert summary["flight_s"] >= summary["lower_bound_s"] > 0
    saved = json.loads((tmp_path / "mission.json").read_text())
    for key in (
        "objects",
        "collisions",
        "unseen_space_entries",
        "planning_s",
        "flight_s",
        "lower_bound_s",
    ):
        assert key in saved
    shots = json.loads((tmp_path / "shots.json").read_text())["shots"]
    assert len(shots) == len(run.shots)
    for row in shots:
        assert row["object"] == "retable" and row["technique"] == "photogrammetry"
        assert len(row["p_cam_map"]) == 3 and row["light"]["collinear"]
        assert (tmp_path / row["image"]).is_file()
    import matplotlib.pyplot as plt

    image = plt.imread(tmp_path / shots[0]["image"])
    assert image[..., 0].std() > 0.05  # a lit, textured view, not a blank
    for figure in ("plan.png", "coverage.png", "contact_sheet.png"):
        assert (tmp_path / figure).stat().st_size > 10_000


def test_skipped_viewpoints_are_retried_as_the_sortie_time_allows(church_mission):
    mission = _mission(church_mission).document("retable").land()
    plan = mission.plan()
    flight = MissionFlight(church_mission.world, mission.lmap, plan, seed=0)
    flight.loop.run(until_s=0.5)
    views = [leg for leg in plan.sorties[0] if leg.shot is not None]
    assert len(views) >= 3
    settings = plan.settings
    # Spent all but enough for the first two: those are flown again, the rest skipped for good.
    here = np.asarray(flight._last()["p_ref_map"], np.float64)
    need, at = [], here
    for leg in views:
        goal = leg.waypoints_map[-1]
        there = np.linalg.norm(goal - at) + np.linalg.norm(plan.column_top_map - goal)
        need.append(2.0 * there / settings.speed_mps + settings.settle_s + 10.0)
        at = goal
    spent = settings.max_sortie_s - need[0] - need[1] - 1e-3
    again = flight._retries(views, flight.loop.t_s - spent)
    assert again == views[:2]
    assert flight.skipped == ["retable"] * (len(views) - 2)
    assert [e["event"] for e in flight.events] == ["retry", "retry"]


def test_the_spec_reads_like_the_api_and_names_its_errors(tmp_path):
    spec = load_spec(default_spec_path())
    assert spec["fly"]["seeds"] >= 20
    mission = mission_from_spec(spec)
    assert sum(len(t.objects) for t in mission.tasks) >= 10
    for bad, message in (
        ({"tasks": []}, "non-empty list"),
        ({"tasks": [{"objects": ["nowhere"]}]}, "unknown object"),
        ({"tasks": [{"objects": ["retable"], "technique": "x"}]}, "task 0"),
        ({"tasks": [{"objects": ["retable"]}], "colour": 1}, "unknown mission keys"),
        ({"tasks": [{"objects": [{"name": "p", "plane": {"centre_map": [0, 0]}}]}]}, "'p'"),
        ({"world": "cathedral", "tasks": [{"objects": ["retable"]}]}, "church"),
        ({"camera": {"lens": 3}, "tasks": [{"objects": ["retable"]}]}, "unknown camera keys"),
    ):
        with pytest.raises(ValueError, match=message):
            mission_from_spec(bad)
    with pytest.raises(FileNotFoundError):
        load_spec(tmp_path / "missing.yaml")
    (tmp_path / "broken.yaml").write_text("tasks: [unclosed\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_spec(tmp_path / "broken.yaml")


def test_mission_plan_command_writes_the_plan_and_refuses_a_bad_spec(tmp_path):
    from dronument.cli import app
    from typer.testing import CliRunner

    spec = tmp_path / "organ.yaml"
    spec.write_text("tasks:\n  - technique: photogrammetry\n    objects: [organ]\n")
    out = tmp_path / "plan"
    result = CliRunner().invoke(app, ["mission", "plan", str(spec), "-o", str(out)])
    assert result.exit_code == 0, result.output
    plan = json.loads((out / "plan.json").read_text())
    assert plan["objects"][0]["name"] == "organ" and plan["shots"] >= 4
    assert (out / "plan.png").is_file()
    spec.write_text("tasks:\n  - objects: [organ]\n    gsd_mm_per_px: 0.01\n")
    result = CliRunner().invoke(app, ["mission", "fly", str(spec), "-o", str(tmp_path / "f")])
    assert result.exit_code != 0 and "needs the camera within" in result.output
    assert not (tmp_path / "f").exists()


def _room_with_a_rope() -> tuple:
    """A 16 x 10 x 6 m hall with four pillars and a painting on each end wall; a 2 cm rope hangs
    from the ceiling between them after the survey (the map does not have it)."""
    from dronument import _core
    from dronument.map.prepare import prepare_map
    from dronument.sim.survey import TlsScanner, simulate_survey
    from dronument.sim.world import World

    B = _core.Primitive.box
    shell = [
        B([-0.3, -5.3, -0.3], [16.3, 5.3, 0.0], "floor"),
        B([-0.3, -5.3, 6.0], [16.3, 5.3, 6.3], "ceiling"),
        B([-0.3, -5.3, 0.0], [0.0, 5.3, 6.0], "wall"),
        B([16.0, -5.3, 0.0], [16.3, 5.3, 6.0], "wall"),
        B([0.0, -5.3, 0.0], [16.0, -5.0, 6.0], "wall"),
        B([0.0, 5.0, 0.0], [16.0, 5.3, 6.0], "wall"),
    ]
    pillars = [
        _core.Primitive.cylinder([x, y, 0.0], 2, 0.3, 0.0, 6.0, "pillar")
        for x, y in ((3.5, -3.2), (12.5, 3.0), (6.0, 3.8), (11.0, -3.6))
    ]
    rope = _core.Primitive.cylinder([8.0, 0.0, 0.0], 2, 0.01, 0.8, 6.0, "rope")
    rope.made_of(_core.Material.THIN)
    surveyed = World(shell + pillars, "hall")
    stations = [[4.0, 0.5, 1.6], [8.0, -2.0, 1.6], [12.0, 0.5, 1.6]]
    scanner = TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4)
    lmap = prepare_map([simulate_survey(surveyed, stations, scanner, progress=False)])
    world = World(shell + pillars + [rope], "hall with a rope")
    paintings = [
        planar("west painting", [0.0, 0.0, 2.5], [1, 0, 0], 3.2, 1.2),
        planar("east painting", [16.0, 0.0, 2.5], [-1, 0, 0], 3.2, 1.2),
    ]
    return world, lmap, paintings


def test_the_depth_camera_keeps_the_vehicle_off_a_rope_the_map_lacks():
    world, lmap, paintings = _room_with_a_rope()
    octree = octree_of(lmap)
    rope_line = np.c_[np.full(20, 8.0), np.zeros(20), np.linspace(1.0, 5.5, 20)]
    assert (np.asarray(octree.occupancy(rope_line)) != 1).all()  # not in the map
    mission = Mission(lmap, [8.0, -3.5, 0.0], paintings, world)
    mission.takeoff().document("west painting", "east painting").land()
    plan = mission.plan()
    # The plan goes straight through the rope: only the camera can know better.
    way = np.vstack([leg.waypoints_map for leg in plan.legs])
    s = np.linspace(0.0, 1.0, 50)[None, :, None]
    along = way[:-1, None, :2] + s * (way[1:, None, :2] - way[:-1, None, :2])
    assert np.linalg.norm(along - [8.0, 0.0], axis=-1).min() < 0.3
    run = mission.fly(seed=2)
    assert run.aborted is None and not run.collided and run.landed
    assert any(e["event"] == "cut" and e["reason"] == "obstacle" for e in run.events)
    assert any(e["event"] == "repair" for e in run.events)
    p = run.p_true_map
    high = (p[:, 2] > 0.8) & (p[:, 2] < 6.0)
    closest = np.linalg.norm(p[high, :2] - [8.0, 0.0], axis=1).min()
    assert closest > 0.45 + 0.3  # the guard's radius and a margin
    assert run.unseen_entries == 0
    summary = evaluate(run, world)
    for obj in summary["objects"]:
        assert obj["coverage"] >= 0.95, obj
    assert summary["collisions"] == 0


def test_a_cut_stops_smoothly_within_its_deceleration():
    from dronument.mission.navigator import stop_trajectory

    v0 = np.array([0.8, -0.3, 0.2])
    stop = stop_trajectory(np.zeros(3), v0, 0.4, 2.0, 10.0, hold_s=1.0)
    assert stop.t_s[0] == pytest.approx(10.0)
    assert np.allclose(stop.v_world[0], v0) and np.allclose(stop.v_world[-1], 0.0)
    assert np.linalg.norm(stop.a_world, axis=1).max() == pytest.approx(2.0, rel=0.01)
    assert np.abs(np.diff(stop.p_world, axis=0)).max() < 0.01  # continuous
    travelled = stop.p_world[-1]
    # Along the motion, no farther than braking at the limit from the start would need twice.
    assert np.allclose(np.cross(travelled, v0), 0.0, atol=1e-9)
    speed = np.linalg.norm(v0)
    assert np.linalg.norm(travelled) == pytest.approx(0.711 * speed**2 / 2.0, rel=0.01)
    assert np.allclose(stop.yaw_rad, 0.4)


@pytest.mark.parametrize("max_resumes", [10, 0])
def test_a_hold_pauses_the_mission_and_it_resumes_once_nothing_demands_it(max_resumes):
    from dataclasses import replace

    from dronument.mission.navigator import NavigationSettings

    world, lmap, paintings = _room_with_a_rope()
    mission = Mission(lmap, [8.0, -3.5, 0.0], paintings, world)
    mission.takeoff().document("west painting").land()
    plan = mission.plan()
    nav = replace(NavigationSettings(), max_resumes=max_resumes)
    flight = MissionFlight(world, lmap, plan, seed=2, navigation=nav)
    tick, ordered = flight._tick, []

    def tick_and_order_a_hold() -> None:
        # The operator (or a cause that clears at once) holds the vehicle 8 s into the flight.
        tick()
        if not ordered and flight.loop.t_s >= 8.0:
            flight.loop.command("hold")
            ordered.append(flight.loop.t_s)

    flight._tick = tick_and_order_a_hold
    run = flight.run()
    events = [e["event"] for e in run.events]
    assert ordered and not run.collided
    if max_resumes == 0:
        assert run.aborted is not None and run.aborted.startswith("supervisor: hold")
        assert not run.landed and "resume" not in events
        return
    assert run.aborted is None and run.landed
    assert events.count("hold") == 1 and events.count("resume") == 1
    hold, resume = (next(e for e in run.events if e["event"] == k) for k in ("hold", "resume"))
    assert nav.hold_pause_s - 0.1 <= resume["t_s"] - hold["t_s"] <= nav.hold_pause_s + 1.2
    assert len(run.shots) == plan.shot_count
    summary = evaluate(run, world)
    assert summary["objects"][0]["coverage"] >= 0.95
