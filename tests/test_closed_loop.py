"""The closed loop on the paper's two situations and a suite of harder ones: outcome, no
collision, positive clearance, determinism, and result.json field by field."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

import hybrid_planner as hp
from hybrid_planner.cli import main
from hybrid_planner.planning import PlannerParams
from hybrid_planner.sim.loop import SimParams
from hybrid_planner.sim.result import WALL_CLOCK_FIELDS

from ._paths import ROOT

SUITE = {
    "fig10_unstructured.yaml": "reached_goal",
    "fig11_semistructured.yaml": "reached_goal",
    "parking_lot.yaml": "reached_goal",
    "suite/staggered.yaml": "reached_goal",
    "suite/crossing.yaml": "reached_goal",
    "suite/head_on.yaml": "reached_goal",
    "suite/slow_leader.yaml": "reached_goal",
    "suite/blocked_lane_oncoming.yaml": "reached_goal",
    "suite/lane_obstacle.yaml": "reached_goal",
    "suite/wall.yaml": "stopped",
    # the behaviours of the closed loop v2 (docs/closed_loop.md)
    "suite/post_at_speed.yaml": "reached_goal",
    "suite/road_closed.yaml": "stopped",
    "suite/kerb_in_lane.yaml": "reached_goal",
    "suite/back_up.yaml": "reached_goal",
    "suite/oncoming_appears.yaml": "reached_goal",
    "suite/oncoming_beyond_range.yaml": "reached_goal",
    "suite/reverse_goal.yaml": "reached_goal",
    "suite/dead_end.yaml": "reached_goal",
}


@pytest.fixture(scope="module")
def results() -> dict[str, hp.Scenario]:
    out = {}
    for name in SUITE:
        scenario = hp.load_scenario(ROOT / "examples" / name)
        out[name] = (scenario, hp.simulate(scenario, seed=0))
    return out


@pytest.mark.parametrize("name", list(SUITE))
def test_suite_outcome(name: str, results: dict) -> None:
    scenario, result = results[name]
    assert result.outcome == SUITE[name], (name, result.outcome, result.collision)
    assert not result.collided
    assert result.min_clearance_m > 0.0
    if SUITE[name] == "reached_goal":
        last = result.agents[0].states[-1]
        goal = scenario.ego.goal
        assert np.hypot(last[1] - goal.x, last[2] - goal.y) <= SimParams().end.goal_tolerance_m
    # every plan well inside the search budget (a count, not the wall clock: the paper's 1 s
    # real-time bound is measured in benchmarks/closed_loop.py)
    cap = PlannerParams().max_expansions
    assert all(p.expanded_nodes < cap for p in result.plans)


def test_wall_stops_in_front_of_it(results: dict) -> None:
    scenario, result = results["suite/wall.yaml"]
    ego = result.agents[0]
    front = ego.states[:, 1] + scenario.ego.vehicle.length - scenario.ego.vehicle.rear_overhang
    assert front.max() < 9.0  # the wall's face is at x = 9
    assert abs(ego.states[-1, 4]) < 0.05
    # why: the behaviour layer concluded there is no way, and says so
    assert result.stop_reason == "no_path"
    assert result.behaviour[-1].to == "safe_stop"
    data = result.to_dict(include_states=False)
    assert data["stop_reason"] == "no_path"
    assert data["behaviour"][-1]["to"] == "safe_stop"
    assert data["behaviour"][-1]["t"] <= result.sim_time_s - 10.0  # stood there 10 s



def test_figure_marks_where_and_why_the_ego_stopped(results: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hybrid_planner.viz.figure import draw_result, title_of

    scenario, result = results["suite/wall.yaml"]
    fig, ax = plt.subplots()
    try:
        draw_result(ax, scenario, result)
        notes = [t for t in ax.texts if t.get_text() == "stopped: no path"]
        assert len(notes) == 1
        last = result.agents[0].states[-1]
        assert notes[0].xy == pytest.approx((last[1], last[2]))
        assert "stopped (no path)" in title_of(result)
    finally:
        plt.close(fig)


def test_every_drive_records_its_behaviour_changes(results: dict) -> None:
    for name, (_scenario, result) in results.items():
        changes = result.behaviour
        times = [c.t for c in changes]
        assert times == sorted(times), name
        # a chain: each change starts where the previous one ended
        assert all(a.to == b.from_ for a, b in itertools.pairwise(changes)), name
        if result.reached_goal:
            assert changes[-1].to == "arrived" and result.stop_reason is None, name
        # the ego drives backwards only in a reverse manoeuvre the behaviour layer planned
        reversed_ = bool(np.any(result.agents[0].states[:, 4] < -0.05))
        planned = any(c.reason.startswith("planned a reverse manoeuvre") for c in changes)
        assert (result.direction_changes > 0) == reversed_, name
        assert not reversed_ or planned, name


def test_fig10_replans_around_the_obstacle(results: dict) -> None:
    _, result = results["fig10_unstructured.yaml"]
    assert result.replans >= 1
    ys = result.agents[0].states[:, 2]
    xs = result.agents[0].states[:, 1]
    # the obstacle covers y in [9, 11] around x = 7.5: the ego passes beside it
    beside = (xs > 6.0) & (xs < 9.0)
    assert np.all(np.abs(ys[beside] - 10.0) > 1.0)


def test_semistructured_stays_on_the_road(results: dict) -> None:
    for name in ("fig11_semistructured.yaml", "suite/lane_obstacle.yaml",
                 "suite/blocked_lane_oncoming.yaml"):
        _scenario, result = results[name]
        assert result.collision is None
        st = result.agents[0].states
        assert np.all((st[:, 2] > 8.0) & (st[:, 2] < 12.0)), name


def test_deterministic_for_a_seed(results: dict) -> None:
    scenario, first = results["fig10_unstructured.yaml"]
    again = hp.simulate(scenario, seed=0)
    a, b = first.to_dict(), again.to_dict()
    for d in (a, b):
        for key in WALL_CLOCK_FIELDS:
            d.pop(key)
    assert a == b


def test_result_json_matches_interface(tmp_path: Path) -> None:
    code = main(["simulate", str(ROOT / "examples" / "fig10_unstructured.yaml"),
                 "--out", str(tmp_path), "--no-animation"])
    assert code == 0
    data = json.loads((tmp_path / "result.json").read_text())
    for key, kind in {
        "scenario": str, "environment": str, "seed": int, "outcome": str, "collided": bool,
        "reached_goal": bool, "sim_time_s": float, "wall_time_s": float,
        "min_clearance_m": float, "replans": int, "plan_time_s": dict, "path_length_m": float,
        "max_lateral_error_m": float, "agents": list, "behaviour": list,
        "direction_changes": int,
    }.items():
        assert isinstance(data[key], kind), key
    assert data["collision"] is None
    assert data["outcome"] in ("reached_goal", "collision", "timeout", "stopped")
    assert data["stop_reason"] is None  # only a stopped drive has one
    assert data["behaviour"][-1]["to"] == "arrived"
    assert data["behaviour"][-1]["t"] == pytest.approx(data["sim_time_s"])
    assert all(set(c) == {"t", "from", "to", "reason"} for c in data["behaviour"])
    assert set(data["plan_time_s"]) >= {"count", "mean", "p50", "p95", "max"}
    ego = data["agents"][0]
    assert ego["id"] == "ego" and {"length", "width", "rear_overhang", "states"} <= set(ego)
    assert len(ego["states"][0]) == 5
    dt = 0.05
    assert ego["states"][1][0] == pytest.approx(dt)
    assert [a["id"] for a in data["agents"]] == ["ego", "crossing"]
    assert (tmp_path / "figure.png").stat().st_size > 10_000
    assert not (tmp_path / "animation.gif").exists()


def test_demo_writes_everything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "reached goal" in out
    for name in ("result.json", "figure.png", "animation.gif"):
        assert (tmp_path / name).stat().st_size > 1000
    gif = (tmp_path / "animation.gif").read_bytes()
    assert gif[:6] in (b"GIF89a", b"GIF87a")


def test_simulate_bad_input_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nenvironment: unstructured\n")
    assert main(["simulate", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.yaml" in err


def test_regression_static_box_that_looks_like_a_mover() -> None:
    """A static box whose fitted centre drifts as the ego sees new faces must not be followed
    as a moving vehicle (it was, at 0.6 m/s, into the box: collision with static:2)."""
    scenario = hp.load_scenario(ROOT / "tests" / "data" / "regression_phantom_mover.yaml")
    result = hp.simulate(scenario, seed=0)
    assert result.collision is None
    assert result.min_clearance_m > 0.0


def test_a_vehicle_first_seen_standing_reports_its_speed_once_it_drives_on() -> None:
    """A vehicle stands for 3 s in view, then drives on at 1 m/s (replayed): the track made
    while it stood is reported moving within 1 s and at its speed (within 0.2 m/s) from 2 s
    after the start. The loop once held it at speed 0 until its box had moved 1.5 m from
    where it was first seen."""
    from hybrid_planner.sim.recording import Recording

    scenario = hp.load_scenario(ROOT / "tests" / "data" / "regression_standing_then_moving.yaml")
    rec = Recording()
    result = hp.simulate(scenario, seed=0, recorder=rec)
    assert result.outcome == "reached_goal" and result.collision is None

    def centre(t: float) -> np.ndarray:  # the replayed vehicle's box centre (1 m ahead of x)
        return np.array([7.0 + min(max(t - 3.0, 0.0), 8.0), 10.0])

    frames = rec.sensed_frames()
    standing = [f for f in frames if 1.0 <= f.t <= 3.0]
    ids = {min(f.tracks, key=lambda tr: np.hypot(*(tr.corners.mean(axis=0) - centre(f.t)))).id
           for f in standing}
    assert len(ids) == 1
    (track_id,) = ids
    for f in frames:
        views = [tr for tr in f.tracks if tr.id == track_id]
        if f.t <= 3.0:
            assert views and not views[0].is_moving and views[0].speed == 0.0
        elif 4.0 <= f.t <= 10.5:
            assert views, f.t
            tr = views[0]
            assert np.hypot(*(tr.corners.mean(axis=0) - centre(f.t))) < 0.5, f.t
            assert tr.is_moving, f.t
            if f.t >= 5.0:
                assert abs(tr.speed - 1.0) <= 0.2, (f.t, tr.speed)


def test_post_on_the_path_at_six_metres_per_second(results: dict) -> None:
    """A 0.3 m post on the path, the ego at 6 m/s with a 10 m sensor: seen, and passed with
    room (shapely: the driven footprints never come near it)."""
    from shapely.geometry import Polygon, box

    scenario, result = results["suite/post_at_speed.yaml"]
    st = result.agents[0].states
    assert st[:, 4].max() >= 5.5  # it did drive at speed
    post = box(29.85, 9.85, 30.15, 10.15)
    g = scenario.ego.vehicle
    gaps = [Polygon(g.corners(x, y, yaw)).distance(post) for _, x, y, yaw, _ in st]
    assert min(gaps) > 0.1


def test_known_road_boundary_across_the_path_stops_before_it(results: dict) -> None:
    scenario, result = results["suite/road_closed.yaml"]
    assert result.stop_reason == "map"
    g = scenario.ego.vehicle
    front = result.agents[0].states[:, 1] + g.length - g.rear_overhang
    assert 13.0 < front.max() < 15.0  # drove up to the closure at x = 15, stopped before it
    assert any(p.reason == "map" for p in result.plans)


def test_known_kerb_in_the_lane_is_passed_in_the_other_lane(results: dict) -> None:
    from shapely.geometry import LineString, Polygon

    scenario, result = results["suite/kerb_in_lane.yaml"]
    kerb = LineString([(13, 8), (13, 9.6), (15, 9.6), (15, 8)])
    g = scenario.ego.vehicle
    st = result.agents[0].states
    gaps = [Polygon(g.corners(x, y, yaw)).distance(kerb) for _, x, y, yaw, _ in st]
    assert min(gaps) > 0.02
    passing = (st[:, 1] > 11.0) & (st[:, 1] < 15.0)  # rear axle while the body is beside it
    assert np.all(st[passing, 2] > 9.6)  # in the other half of the road
    assert result.plans[0].reason == "map"  # planned from the map, before any return


@pytest.mark.parametrize("name", ["suite/back_up.yaml", "suite/reverse_goal.yaml",
                                  "suite/dead_end.yaml"])
def test_reverse_manoeuvres_are_driven_backwards(name: str, results: dict) -> None:
    _, result = results[name]
    st = result.agents[0].states
    assert result.direction_changes >= 1
    assert st[:, 4].min() < -0.2  # really backwards
    assert st[:, 4].min() >= -1.0 - 0.05  # at most the reverse speed limit
    assert any(c.to == "manoeuvre" and c.reason == "planned a reverse manoeuvre"
               for c in result.behaviour)


@pytest.mark.parametrize("name", ["suite/back_up.yaml", "suite/dead_end.yaml",
                                  "suite/oncoming_appears.yaml"])
def test_deterministic_with_reverse_manoeuvres(name: str, results: dict) -> None:
    scenario, first = results[name]
    assert first.direction_changes >= 1
    again = hp.simulate(scenario, seed=0)
    a, b = first.to_dict(), again.to_dict()
    for d in (a, b):
        for key in WALL_CLOCK_FIELDS:
            d.pop(key)
    assert a == b


def test_oncoming_vehicle_that_appears_mid_pass_is_given_way_to(results: dict) -> None:
    """Issue 13 item 5: the ego is round the obstacle's near end in the other lane when an
    oncoming car (replayed: it does not react) enters the scene. The ego backs into its own
    lane behind the obstacle, waits there until the car has passed, then goes round."""
    from shapely.geometry import Polygon, box

    scenario, result = results["suite/oncoming_appears.yaml"]
    assert result.reached_goal and result.collision is None
    reasons = [c.reason for c in result.behaviour]
    assert "planned a reverse manoeuvre to give way" in reasons
    assert "gave way: waiting for the traffic to pass" in reasons
    assert result.direction_changes >= 1
    ego, car = result.agents[0], result.agents[1]
    g, gc = scenario.ego.vehicle, scenario.vehicles[0].vehicle
    own_lane = box(0.0, 8.0, 40.0, 10.0)  # y in [8, 10]: the ego's lane
    beside = 0
    for row in car.states:
        k = int(np.argmin(np.abs(ego.states[:, 0] - row[0])))
        e = ego.states[k]
        fp = Polygon(g.corners(e[1], e[2], e[3]))
        fc = Polygon(gc.corners(row[1], row[2], row[3]))
        assert fp.distance(fc) > 0.0
        # while the car comes by (not yet behind the ego's rear), the ego is in its lane
        if fc.distance(fp) < 3.0 and row[1] + gc.rear_overhang > e[1] - g.rear_overhang:
            beside += 1
            assert own_lane.buffer(1e-6).contains(fp), row[0]
    assert beside > 0
    # the ego got past the obstacle (x 10.75 .. 13.25) only once the car had gone by it
    t_past = ego.states[np.argmax(ego.states[:, 1] > 13.25), 0]
    k = int(np.argmin(np.abs(car.states[:, 0] - t_past)))
    assert t_past > 0 and (k == len(car.states) - 1 or car.states[k, 1] < 10.75)


def test_b_orca_car_from_beyond_sensor_range_and_the_ego_resolve(results: dict) -> None:
    """The oncoming car is a B-ORCA agent that starts beyond the sensor's range: the ego,
    already beside the obstacle, gives way, the car waits and passes, the ego goes round.
    Neither collides, and they never stand nose to nose until the end."""
    from shapely.geometry import Polygon

    scenario, result = results["suite/oncoming_beyond_range.yaml"]
    assert result.reached_goal and result.collision is None and not result.traffic_contacts
    ego, car = result.agents[0], result.agents[1]
    g, gc = scenario.ego.vehicle, scenario.vehicles[0].vehicle
    # the car was far out of the sensor's range when the ego planned its way round the
    # obstacle through the other lane (and at most at its edge when the ego entered it)
    t_plan = next(p.t for p in result.plans if p.status == "FOUND")
    k = int(np.argmin(np.abs(ego.states[:, 0] - t_plan)))
    front = car.states[k, 1] - (gc.length - gc.rear_overhang)
    assert front - ego.states[k, 1] > scenario.sensor.range_m + 5.0
    top = np.array([g.corners(e[1], e[2], e[3])[:, 1].max() for e in ego.states])
    k = int(np.argmax(top > 10.0))
    front = car.states[k, 1] - (gc.length - gc.rear_overhang)
    assert k > 0 and front - ego.states[k, 1] > scenario.sensor.range_m - 1.0
    assert "planned a reverse manoeuvre to give way" in [c.reason for c in result.behaviour]
    # the car reaches the ego's start, past the obstacle
    assert car.states[-1, 1] < 8.0
    for row in car.states:
        e = ego.states[int(np.argmin(np.abs(ego.states[:, 0] - row[0])))]
        assert Polygon(g.corners(e[1], e[2], e[3])).distance(
            Polygon(gc.corners(row[1], row[2], row[3]))) > 0.0


def test_goal_heading_that_needs_a_reverse_is_reached_facing_it(results: dict) -> None:
    """The goal faces back along the corridor the ego came up (7 m wide, too narrow to turn
    round forwards): it stands at the path's end, plans to the goal pose with reverse, and
    arrives facing the goal's heading."""
    scenario, result = results["suite/reverse_goal.yaml"]
    last = result.agents[0].states[-1]
    err = np.degrees(abs(np.angle(np.exp(1j * (last[3] - scenario.ego.goal.yaw)))))
    assert err <= SimParams().end.goal_tolerance_deg
    assert any(p.reason == "goal" and p.status == "FOUND" for p in result.plans)


def test_dead_end_start_backs_out_instead_of_driving_in(results: dict) -> None:
    """Nose-in in a bay, its reference behind it: the ego never drives further into the dead
    end; its first plan (reason heading) is a manoeuvre that begins backwards; its driven
    footprints stay clear of the bay's walls (shapely)."""
    from shapely.geometry import Polygon, box

    scenario, result = results["suite/dead_end.yaml"]
    st = result.agents[0].states
    assert st[:, 1].max() <= scenario.ego.pose.x + 0.01  # never towards the end wall
    first_move = np.nonzero(np.abs(st[:, 4]) > 0.05)[0][0]
    assert st[first_move, 4] < 0.0  # it starts backwards
    assert result.plans[0].reason == "heading" and result.plans[0].status == "FOUND"
    walls = [box(16.0, 9.6, 21.0, 10.2), box(16.0, 5.8, 21.0, 6.4), box(21.0, 5.8, 21.6, 10.2)]
    g = scenario.ego.vehicle
    gaps = [Polygon(g.corners(x, y, yaw)).distance(w) for _, x, y, yaw, _ in st for w in walls]
    assert min(gaps) > 0.1


def test_regression_goal_short_of_the_last_waypoint_is_driven_not_an_internal_error(
        tmp_path: Path) -> None:
    """The reference was the waypoints with the goal appended: a goal short of the last
    waypoint made it turn back on itself, TrackPath refused it and ``simulate`` ended with an
    internal error (exit 1). The reference now ends at the goal."""
    from hybrid_planner.control import TrackPath
    from hybrid_planner.geometry import Pose
    from hybrid_planner.sim.loop import reference_to_goal

    for goal in (Pose(14.0, 10.0, 0.0), Pose(16.0, 10.0, np.pi), Pose(1.0, 10.0, 0.0),
                 Pose(16.0, 12.0, np.radians(100.0))):
        ref = reference_to_goal(np.array([[2.0, 10.0], [16.0, 10.0]]), goal, 0.25)
        TrackPath(ref)  # a forward path the tracker takes
        assert tuple(ref[-1, :2]) == (goal.x, goal.y)
    text = (ROOT / "examples" / "suite" / "reverse_goal.yaml").read_text()
    text = text.replace("goal: {x: 16.0, y: 10.0, yaw_deg: 180}",
                        "goal: {x: 14.0, y: 10.0, yaw_deg: 0}").replace("duration_s: 60",
                                                                         "duration_s: 20")
    assert "x: 14.0" in text
    scenario_file = tmp_path / "short_goal.yaml"
    scenario_file.write_text(text)
    assert main(["simulate", str(scenario_file), "--out", str(tmp_path / "out"),
                 "--no-animation"]) == 0
    data = json.loads((tmp_path / "out" / "result.json").read_text())
    assert data["outcome"] == "reached_goal"
