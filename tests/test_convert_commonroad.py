"""The CommonRoad importer on the sample files (skipped without the optional commonroad-io)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from hybrid_planner.cli import main
from hybrid_planner.errors import InputError
from hybrid_planner.scenario.io import load_scenario, write_scenario

from ._paths import DATA

CR = DATA / "commonroad"
BAY = CR / "ZAM_Loading_Bay-1_1_T.xml"
US101 = CR / "USA_US101-3_3_T-1.xml"

pytest.importorskip("commonroad")

from hybrid_planner.convert.commonroad import (  # noqa: E402 - after the skip
    COMMONROAD_EGO,
    CommonRoadParams,
    convert_commonroad,
    planning_problem_ids,
    read_commonroad,
)


def test_dynamic_obstacles_keep_their_recorded_states() -> None:
    s = convert_commonroad(US101).scenario
    cr, _ = read_commonroad(US101)
    # the 12 recorded cars all take part, 3 of them from when they enter the window
    assert s.environment == "semistructured" and len(s.vehicles) == 12
    assert sum(v.appear_s > 0 for v in s.vehicles) == 3
    for v in s.vehicles:
        ob = cr.obstacle_by_id(int(v.id.removeprefix("cr")))
        assert v.vehicle.length == pytest.approx(ob.obstacle_shape.length)
        assert v.vehicle.width == pytest.approx(ob.obstacle_shape.width)
        states = [st for st in [ob.initial_state, *ob.prediction.trajectory.state_list]
                  if st.time_step * cr.dt >= v.appear_s - 1e-9][:len(v.trajectory)]
        for (t, x, y, yaw), st in zip(v.trajectory, states, strict=True):
            assert t == pytest.approx(st.time_step * cr.dt)
            # rear axle + centre offset along the heading = CommonRoad's centre position
            centre = np.array([x, y]) + v.vehicle.center_offset * np.array(
                [math.cos(yaw), math.sin(yaw)])
            assert np.allclose(centre, st.position, atol=1e-9)
            assert math.cos(yaw - st.orientation) == pytest.approx(1.0)
        if v.appear_s > 0:  # one recorded step earlier it was not inside the window yet
            before = next(st for st in [ob.initial_state, *ob.prediction.trajectory.state_list]
                          if st.time_step == round(v.appear_s / cr.dt) - 1)
            b = v.vehicle.center_offset
            rx = before.position[0] - b * math.cos(before.orientation)
            ry = before.position[1] - b * math.sin(before.orientation)
            c = v.vehicle.corners(rx, ry, before.orientation)
            x0, y0, x1, y1 = s.bounds
            assert c[:, 0].min() < x0 or c[:, 0].max() > x1 or c[:, 1].min() < y0 \
                or c[:, 1].max() > y1


def test_loading_bay_has_twelve_problems_each_converted() -> None:
    ids = planning_problem_ids(BAY)
    assert ids == list(range(100, 112))
    _cr, problems = read_commonroad(BAY)
    for pid in ids:
        r = convert_commonroad(BAY, pid)
        s = r.scenario
        assert r.planning_problem_id == pid and s.name.endswith(f"-pp{pid}")
        # Road boundaries are obstacles here; the lanelet edges would wall off the bays.
        assert s.environment == "unstructured" and s.road is None
        assert 3 <= len(s.static_obstacles) <= 10
        assert s.planner_overrides == {"reverse": True}
        pp = problems.planning_problem_dict[pid]
        init = pp.initial_state
        # Golden: the start is CommonRoad's centre moved back to the rear axle (1.4227 m).
        back = COMMONROAD_EGO.center_offset
        assert back == pytest.approx(1.4227)
        assert s.ego.pose.x == pytest.approx(init.position[0] - back * math.cos(init.orientation))
        assert s.ego.pose.y == pytest.approx(init.position[1] - back * math.sin(init.orientation))
        goal = pp.goal.state_list[0]
        region = goal.position.shapely_object
        mid = 0.5 * (goal.orientation.start + goal.orientation.end)
        assert s.ego.goal.yaw == pytest.approx(mid, abs=1e-9)
        gx = s.ego.goal.x + back * math.cos(mid)
        gy = s.ego.goal.y + back * math.sin(mid)
        # The vehicle centre lies in the goal region: at its centroid, or where the footprint
        # keeps 0.5 m from the walls (problem 105 has only 0.06 m at the centroid).
        assert region.buffer(1e-6).contains(Point(gx, gy))
        fp = Polygon(s.ego.vehicle.corners(s.ego.goal.x, s.ego.goal.y, s.ego.goal.yaw))
        clear = min(fp.distance(Polygon(p)) for p in s.obstacle_polygons)
        at_centroid = math.hypot(gx - region.centroid.x, gy - region.centroid.y) < 1e-9
        assert clear >= 0.5
        if pid in (100, 101, 109):  # roomy at the centroid
            assert at_centroid
        # No lanelet leads to the bays: the reference is planned on the walls (the straight
        # segment start -> goal ran through the dock building), forward up to where the
        # plan turns to reverse into the bay; the car along it keeps the planning margin.
        path = np.asarray(s.ego.path)
        assert "planned on the static obstacles" in " ".join(r.notes)
        assert np.allclose(path[0], [s.ego.pose.x, s.ego.pose.y])
        seg = np.diff(path, axis=0)
        yaw = np.arctan2(seg[:, 1], seg[:, 0])
        assert np.all(np.cos(np.diff(yaw)) > 0.9)  # never folds back (no cusp inside)
        walls = [Polygon(q) for q in s.obstacle_polygons]
        for (x, y), a in zip(path[:-1], yaw, strict=True):
            car = Polygon(s.ego.vehicle.corners(x, y, a))
            assert min(car.distance(w) for w in walls) >= 0.3 - 0.05
        assert s.duration_s > 1.5 * 35.0 / s.ego.desired_speed  # the manoeuvre has time


def test_window_crops_a_big_map() -> None:
    cr, _ = read_commonroad(BAY)
    s = convert_commonroad(BAY, 105).scenario
    x0, y0, _x1, y1 = s.bounds
    assert y1 - y0 < 80  # the map is 1100 m long
    assert len(s.static_obstacles) < len(cr.static_obstacles)
    for poly in s.obstacle_polygons:
        assert poly[:, 0].min() >= x0 - 1e-9 and poly[:, 1].max() <= y1 + 1e-9
    wider = convert_commonroad(BAY, 105, CommonRoadParams(margin_m=30.0)).scenario
    assert wider.bounds[0] == pytest.approx(x0 - 15.0)


def test_time_only_goal_is_placed_along_the_route() -> None:
    r = convert_commonroad(CR / "FRA_Anglet-1_1_T-1.xml")
    s = r.scenario
    note = next(n for n in r.notes if "time-only" in n)
    assert "time step 33" in note
    path = s.ego.path
    assert len(path) > 2  # follows the route, not a straight chord
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    # where the ego is at the goal time (3.3 s) at its desired speed, plus its stop at 0.8 m/s^2
    v = s.ego.desired_speed
    assert length == pytest.approx(v * 3.3 + v**2 / 1.6, abs=1.5)
    # the goal heading is the lane's
    d = path[-1] - path[-2]
    assert math.cos(math.atan2(d[1], d[0]) - s.ego.goal.yaw) > 0.99


def test_goal_region_with_a_time_window_is_entered_in_time_not_at_its_middle() -> None:
    """DEU_Dresden's goal region is a lanelet entered 83 m ahead, to be reached by 15 s; its
    middle lies 445 m ahead (round 2 put the goal there, out of reach in time). The goal now
    lies inside the region where the ego at its desired speed is at 15 s, plus its stop."""
    from shapely.geometry import LineString

    from hybrid_planner.convert.commonroad import _shapely

    f = CR / "DEU_Dresden-49_2_I-1.cr.xml"
    r = convert_commonroad(f)
    s = r.scenario
    cr, problems = read_commonroad(f)
    goal = problems.planning_problem_dict[r.planning_problem_id].goal.state_list[0]
    region = _shapely(goal.position)
    b = COMMONROAD_EGO.center_offset
    g = s.ego.goal
    centre = Point(g.x + b * math.cos(g.yaw), g.y + b * math.sin(g.yaw))
    assert region.buffer(1e-6).contains(centre)
    length = LineString(s.ego.path).length
    v = s.ego.desired_speed
    t_close = goal.time_step.end * cr.dt
    assert 83.0 < length <= v * t_close + v**2 / 1.6 + 3.0  # (+ the Hermite joins)
    assert any("inside the goal region" in n for n in r.notes)


def test_road_option() -> None:
    lanes = convert_commonroad(US101, params=CommonRoadParams(road="none")).scenario
    assert lanes.environment == "unstructured" and lanes.road is None


def test_fast_recorded_speeds_are_clipped_and_noted(tmp_path: Path) -> None:
    from hybrid_planner.scenario.model import MAX_SPEED_MPS

    src = CR / "ZAM_Tutorial-1_2_T-1.xml"
    r = convert_commonroad(src)
    assert r.scenario.ego.speed == 22.0  # under the format's 30 m/s: kept
    assert not any("clipped" in n for n in r.notes if n.startswith("ego"))
    # the parked vehicle is a static obstacle
    assert len(r.scenario.static_obstacles) == 1
    # the same planning problem starting at 35 m/s: clipped to the format's limit, noted
    text = src.read_text()
    head, sep, problem = text.partition('<planningProblem id="100">')
    fast = tmp_path / "fast.xml"
    fast.write_text(head + sep + problem.replace("<exact>22.0</exact>", "<exact>35.0</exact>",
                                                 1))
    r = convert_commonroad(fast)
    assert r.scenario.ego.speed == MAX_SPEED_MPS == 30.0
    assert any(n.startswith("ego: start speed 35.0 m/s clipped to the format's 30 m/s")
               for n in r.notes)


def test_bad_inputs_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<commonRoad><oops")
    with pytest.raises(InputError, match="not a readable CommonRoad file"):
        convert_commonroad(bad)
    with pytest.raises(InputError, match=r"no planning problem 5 \(it has 100, 101"):
        convert_commonroad(BAY, 5)
    with pytest.raises(InputError, match="has no planning problem"):
        convert_commonroad(CR / "test_reading_obstacles.xml")
    with pytest.raises(InputError, match="start footprint touches static obstacle 3"):
        convert_commonroad(CR / "test_reading_all.xml")
    with pytest.raises(InputError, match="no such file"):
        convert_commonroad(tmp_path / "missing.xml")
    out = tmp_path / "x.yaml"
    for argv in (["convert", "commonroad", str(bad), "--out", str(out)],
                 ["convert", "commonroad", str(BAY), "--out", str(out),
                  "--planning-problem", "5"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(argv[2])
    assert not out.exists()


def test_missing_extra_is_explained(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "commonroad.common.file_reader", None)
    with pytest.raises(InputError, match=r"hybrid-planner\[commonroad\]"):
        convert_commonroad(BAY)


def test_command_writes_a_valid_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bay.yaml"
    assert main(["convert", "commonroad", str(BAY), "--out", str(out),
                 "--planning-problem", "107"]) == 0
    captured = capsys.readouterr()
    assert "pp107" in captured.out and "note:" in captured.err
    assert main(["validate", str(out)]) == 0


def _data_problems() -> list[tuple[str, int]]:
    out = []
    for f in sorted(CR.glob("*.xml")):
        ids = planning_problem_ids(f)
        out += [(f.name, pid) for pid in ids[:1]]  # the loading bay's 12 are tested above
    return out


@pytest.mark.parametrize(("name", "pid"), _data_problems())
def test_data_file_converts_round_trips_and_keeps_no_boundary_inside_the_lanelets(
        name: str, pid: int, tmp_path: Path) -> None:
    from shapely.geometry import LineString

    from hybrid_planner.convert.commonroad import drivable_area

    try:
        r = convert_commonroad(CR / name, pid)
    except InputError as exc:
        assert "start footprint touches static obstacle" in str(exc)  # test_reading_all
        return
    s = r.scenario
    out = tmp_path / "s.yaml"
    write_scenario(s, out)
    assert load_scenario(out) == s
    cr, _ = read_commonroad(CR / name)
    assert len(s.vehicles) <= len(cr.dynamic_obstacles)
    x0, y0, x1, y1 = s.bounds
    for v in s.vehicles:
        assert v.trajectory is not None
        assert v.trajectory[0, 0] == pytest.approx(v.appear_s)  # from where it enters
        assert np.allclose(np.diff(v.trajectory[:, 0]), cr.dt)
        for _t, x, y, yaw in v.trajectory:
            c = v.vehicle.corners(x, y, yaw)
            assert c[:, 0].min() >= x0 and c[:, 0].max() <= x1
            assert c[:, 1].min() >= y0 and c[:, 1].max() <= y1
    if not cr.lanelet_network.lanelets:
        assert s.road is None
        return
    # the union of the lanelet polygons, computed here from the vertices
    from shapely.ops import unary_union

    union = unary_union([Polygon(np.vstack([lt.left_vertices, lt.right_vertices[::-1]]))
                         .buffer(0.01) for lt in cr.lanelet_network.lanelets])
    inner = union.buffer(-0.1)
    inside = sum(LineString(b).intersection(inner).length for b in s.road_boundaries)
    assert inside < 1e-6, f"{inside:.2f} m of road boundary inside the lanelets"
    assert drivable_area(cr.lanelet_network).symmetric_difference(union).area < 0.01 * union.area
    if s.road is not None:
        # the reference path (rear-axle waypoints) stays on the lanelets
        assert max(union.distance(Point(q)) for q in s.ego.path) < 1e-6
    if s.road is not None and len(s.ego.path) > 2:
        # Waypoints every ~0.25 m (the loop gives each segment one heading: a thinned polyline
        # kinked at every vertex made the front-axle reference jump and Stanley steer to full
        # lock at 9 m/s, an infeasible solution for KS), joined smoothly to the start and
        # goal poses (no kink where the start lies off the lane's centre).
        path = np.asarray(s.ego.path)
        seg = np.diff(path, axis=0)
        assert np.hypot(*seg.T).max() < 0.3
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        assert abs(math.remainder(heading[0] - s.ego.pose.yaw, math.tau)) < 0.05
        assert abs(math.remainder(heading[-1] - s.ego.goal.yaw, math.tau)) < 0.1
        # and a boundary is the outline: every vertex lies on the union's edge
        edge = union.boundary
        assert max(edge.distance(Point(q)) for b in s.road_boundaries for q in b) < 0.1


def test_missing_checker_is_explained(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    from hybrid_planner.convert.commonroad_solution import check_solution

    monkeypatch.setitem(sys.modules, "commonroad_dc", None)
    with pytest.raises(InputError, match=r"commonroad-drivability-checker .*"
                                         r"hybrid-planner\[commonroad\]"):
        check_solution(BAY, tmp_path / "s.xml")
    assert main(["check-solution", str(BAY), str(tmp_path / "s.xml")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_goal_met_at_the_initial_state_still_writes_a_checkable_solution(
        tmp_path: Path) -> None:
    """test_reading_intersection_traffic_sign's goal is the time window [0, 1] only: the initial
    state meets it. A one-state solution made the checker raise (round 2); now the solution
    keeps two states and the checker accepts it."""
    pytest.importorskip("commonroad_dc")
    from hybrid_planner.convert.commonroad_solution import check_solution, write_solution
    from hybrid_planner.sim.loop import simulate

    f = CR / "test_reading_intersection_traffic_sign.xml"
    imp = convert_commonroad(f)
    r = simulate(imp.scenario, seed=0)
    ego = next(a for a in r.agents if a.id == "ego")
    # the loop ends at the first checked step in the goal (0.1 s): two states
    assert r.outcome == "reached_goal" and r.sim_time_s == pytest.approx(0.1)
    w = write_solution(f, imp.planning_problem_id, ego.states, tmp_path / "s.xml")
    assert w.states == 2
    verdict = check_solution(f, tmp_path / "s.xml")
    assert verdict.valid, verdict.reason
    # a longer drive is cut after its first state in the goal, keeping two
    e = imp.scenario.ego
    standing = np.array([[0.05 * k, e.pose.x, e.pose.y, e.pose.yaw, 0.0] for k in range(21)])
    w = write_solution(f, imp.planning_problem_id, standing, tmp_path / "s2.xml")
    assert w.states == 2 and "checker needs two" in " ".join(w.notes)
    assert check_solution(f, tmp_path / "s2.xml").valid


@pytest.mark.parametrize(("name", "pid"), [
    ("ZAM_Loading_Bay-1_1_T.xml", 101), ("USA_US101-3_3_T-1.xml", 396),
    ("ZAM_Tutorial-1_1_T-1.xml", 100), ("test_reading_planning_problem.xml", 1000),
    ("DEU_Flensburg-31_1_T-1.xml", 123)])
def test_goal_regions_agree_with_commonroads_own_goal_test(name: str, pid: int) -> None:
    """The converted goal regions hold for exactly the states commonroad-io's
    ``GoalRegion.is_reached`` accepts (vehicle centre, orientation, velocity, time step), on
    states sampled around the goal: the loop's goal test is the CommonRoad goal."""
    from commonroad.scenario.state import KSState

    f = CR / name
    imp = convert_commonroad(f, pid)
    s = imp.scenario
    cr, problems = read_commonroad(f)
    pp = problems.planning_problem_dict[pid]
    regions = s.ego.goal_regions
    assert regions and "reached in the CommonRoad goal" in " ".join(imp.notes)
    goal_states = pp.goal.state_list
    rng = np.random.default_rng(0)
    b = s.ego.vehicle.center_offset
    g = s.ego.goal
    # centres around the goal pose's centre and the regions' corners, headings around the
    # goal's, speeds around the goal's interval, time steps around its window
    corners = np.vstack([r.polygon for r in regions])
    t_lo = min(int(getattr(gs.time_step, "start", 0)) for gs in goal_states)
    t_hi = max(int(getattr(gs.time_step, "end", 0)) for gs in goal_states)
    hits = misses = 0
    for k in range(600):
        base = (g.x + b * math.cos(g.yaw), g.y + b * math.sin(g.yaw)) if k % 2 else \
            corners[rng.integers(len(corners))]
        spread = 0.05 if k % 4 < 2 else 1.0
        cx, cy = base[0] + rng.normal(0, spread), base[1] + rng.normal(0, spread)
        yaw = g.yaw + rng.normal(0, 0.003 if k % 3 else 0.5)
        v = float(rng.choice([0.0, rng.uniform(-2, 12)]))
        step = int(rng.integers(max(t_lo - 3, 0), min(t_hi, 400) + 4))
        theirs = bool(pp.goal.is_reached(KSState(
            position=np.array([cx, cy]), orientation=yaw, velocity=v, steering_angle=0.0,
            time_step=step)))
        t = (step - int(pp.initial_state.time_step)) * cr.dt
        ours = any(r.holds(t, cx - b * math.cos(yaw), cy - b * math.sin(yaw), yaw, v,
                           s.ego.vehicle) for r in regions)
        assert ours == theirs, (k, cx, cy, yaw, v, step)
        hits += theirs
        misses += not theirs
    assert hits >= 10 and misses >= 10  # both answers were exercised
    # and the goal pose (standing, at a step in the window) meets it
    t_in = (max(t_lo, int(pp.initial_state.time_step)) - int(pp.initial_state.time_step)) * cr.dt
    assert any(r.holds(t_in, g.x, g.y, g.yaw, 0.0, s.ego.vehicle) for r in regions)


def test_a_circle_keeps_its_radius() -> None:
    """commonroad-io 2024.3's Circle.shapely_object has half the radius; goal circles and
    circular obstacles are built from the radius itself."""
    from commonroad.geometry.shape import Circle

    from hybrid_planner.convert.commonroad import _shapely

    geom = _shapely(Circle(2.0, np.array([10.0, 0.0])))
    assert geom.area == pytest.approx(math.pi * 4.0, rel=1e-3)
    assert geom.contains(Point(11.99, 0.0)) and not geom.contains(Point(12.01, 0.0))


def test_an_invalid_solution_says_which_checks_failed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """test_reading_planning_problem has no lanelets: valid_solution raises building the road
    boundary; the other checks are run one by one and pass."""
    pytest.importorskip("commonroad_dc")
    from hybrid_planner.convert.commonroad_solution import CHECKS, check_solution, write_solution
    from hybrid_planner.sim.loop import simulate

    f = CR / "test_reading_planning_problem.xml"
    imp = convert_commonroad(f)
    r = simulate(imp.scenario, seed=0)
    assert r.outcome == "reached_goal"
    ego = next(a for a in r.agents if a.id == "ego")
    write_solution(f, imp.planning_problem_id, ego.states, tmp_path / "s.xml")
    v = check_solution(f, tmp_path / "s.xml")
    assert not v.valid and "IndexError" in v.reason
    assert dict(v.checks) == {CHECKS[0]: True, CHECKS[1]: True, CHECKS[2]: True,
                              CHECKS[3]: None, CHECKS[4]: True}
    assert v.failed == (CHECKS[3],)
    assert main(["check-solution", str(f), str(tmp_path / "s.xml")]) == 1
    out = capsys.readouterr().out
    assert "could not run: stays on the lanelets" in out and "passed: goal reached" in out


@pytest.mark.slow
def test_a_loading_bay_drive_meets_the_goal_but_leaves_the_lanelets(tmp_path: Path) -> None:
    """The loading bay's goal regions lie 20 m off its lanelets (a road beside the bays):
    a drive that meets the goal (standing, within 0.005 rad) is feasible and collision-free,
    and valid_solution refuses it only for leaving the lanelets."""
    pytest.importorskip("commonroad_dc")
    from hybrid_planner.convert.commonroad import _shapely, drivable_area
    from hybrid_planner.convert.commonroad_solution import CHECKS, check_solution, write_solution
    from hybrid_planner.sim.loop import simulate

    cr, problems = read_commonroad(BAY)
    goal = problems.planning_problem_dict[102].goal.state_list[0]
    assert _shapely(goal.position).distance(drivable_area(cr.lanelet_network)) > 15.0
    imp = convert_commonroad(BAY, 102)
    r = simulate(imp.scenario, seed=0)
    assert r.outcome == "reached_goal" and r.collision is None
    ego = next(a for a in r.agents if a.id == "ego")
    assert ego.states[-1, 4] == 0.0
    w = write_solution(BAY, 102, ego.states, tmp_path / "s.xml")
    v = check_solution(BAY, tmp_path / "s.xml")
    assert not v.valid and w.states >= 2
    assert v.failed == (CHECKS[3],)
