"""Synthetic CommonRoad junctions built with commonroad-io: the road boundary is the outline of
the lanelets (never a wall across the junction), the reference path follows the route planner
through the turn, recorded traffic enters late or is left out when it collides, and a drive
through the junction writes a solution CommonRoad's checker accepts."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("commonroad")
pytest.importorskip("commonroad_route_planner")
pytest.importorskip("commonroad_dc")

from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from hybrid_planner.cli import main
from hybrid_planner.convert.commonroad import COMMONROAD_EGO, convert_commonroad

W = 3.5  # lane width
J = 7.0  # half size of the junction box
ARM = 50.0


def _lanelet(lid: int, centre: np.ndarray, succ: list[int]) -> Any:
    from commonroad.scenario.lanelet import Lanelet

    d = np.gradient(centre, axis=0)
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    # rounded, so that neighbours share their vertices exactly (as in real maps: the checker's
    # triangulation crashes on near-duplicate vertices)
    return Lanelet(np.round(centre + 0.5 * W * n, 3), np.round(centre, 3),
                   np.round(centre - 0.5 * W * n, 3), lid, successor=succ)


def _line(p0: tuple[float, float], p1: tuple[float, float], n: int = 20) -> np.ndarray:
    return np.linspace(p0, p1, n)


def _arc(p0: tuple[float, float], h0: float, turn: int, radius: float, n: int = 30
         ) -> np.ndarray:
    """A quarter circle from p0 heading h0, turning left (+1) or right (-1)."""
    cx = p0[0] - turn * radius * math.sin(h0)
    cy = p0[1] + turn * radius * math.cos(h0)
    a0 = math.atan2(p0[1] - cy, p0[0] - cx)
    a = a0 + turn * np.linspace(0.0, math.pi / 2, n)
    return np.column_stack([cx + radius * np.cos(a), cy + radius * np.sin(a)])


# Arms: (name, entry point into the junction, heading into the junction). Right-hand traffic.
H = 0.5 * W
ARMS = {"W": ((-J, -H), 0.0), "E": ((J, H), math.pi), "S": ((H, -J), math.pi / 2),
        "N": ((-H, J), -math.pi / 2)}
EXIT = {"W": ((-J, H), math.pi), "E": ((J, -H), 0.0), "S": ((-H, -J), -math.pi / 2),
        "N": ((H, J), math.pi / 2)}


def _junction(arms: str) -> list[Any]:
    """In- and out-lanelets of every arm, and through, right and left lanelets across."""
    ids: dict[str, int] = {}
    lanes: list[tuple[int, np.ndarray, list[str]]] = []
    for k, a in enumerate(arms):
        ids[f"in{a}"], ids[f"out{a}"] = 10 + k, 20 + k
    nxt = 30
    across: dict[str, list[int]] = {a: [] for a in arms}
    for a in arms:
        (p, h) = ARMS[a]
        for b in arms:
            if b == a:
                continue
            q, hq = EXIT[b]
            turn = round(math.degrees((hq - h + math.pi) % (2 * math.pi) - math.pi))
            if turn == 0:
                centre = _line(p, q)
            elif turn in (90, -90):
                side = 1 if turn == 90 else -1
                radius = abs((q[0] - p[0]) if abs(math.cos(h)) > 0.5 else (q[1] - p[1]))
                centre = _arc(p, h, side, radius)
            else:
                continue
            ids[f"{a}{b}"] = nxt
            lanes.append((nxt, centre, [f"out{b}"]))
            across[a].append(nxt)
            nxt += 1
    out = []
    for a in arms:
        (p, h) = ARMS[a]
        start = (p[0] - (ARM - J) * math.cos(h), p[1] - (ARM - J) * math.sin(h))
        out.append(_lanelet(ids[f"in{a}"], _line(start, p), across[a]))
        q, hq = EXIT[a]
        end = (q[0] + (ARM - J) * math.cos(hq), q[1] + (ARM - J) * math.sin(hq))
        out.append(_lanelet(ids[f"out{a}"], _line(q, end), []))
    for lid, centre, succ in lanes:
        out.append(_lanelet(lid, centre, [ids[s] for s in succ]))
    return out


def _car(oid: int, states: list[tuple[int, float, float, float, float]]) -> Any:
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import InitialState, KSState
    from commonroad.scenario.trajectory import Trajectory

    shape = Rectangle(4.5, 1.8)
    t, x, y, yaw, v = states[0]
    init = InitialState(position=np.array([x, y]), orientation=yaw, velocity=v, time_step=t,
                        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)
    rest = [KSState(position=np.array([x, y]), orientation=yaw, velocity=v, time_step=t,
                    steering_angle=0.0) for t, x, y, yaw, v in states[1:]]
    pred = TrajectoryPrediction(Trajectory(states[1][0], rest), shape)
    return DynamicObstacle(oid, ObstacleType.CAR, shape, init, pred)


def _straight(oid: int, p0: tuple[float, float], heading: float, speed: float, steps: int,
              dt: float = 0.1) -> Any:
    return _car(oid, [(k, p0[0] + speed * k * dt * math.cos(heading),
                       p0[1] + speed * k * dt * math.sin(heading), heading, speed)
                      for k in range(steps)])


def _write(tmp: Path, name: str, arms: str, start_arm: str, goal_arm: str,
           cars: tuple[Any, ...] = (), before: float = 25.0, after: float = 20.0,
           speed: float = 3.0) -> Path:
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.lanelet import LaneletNetwork
    from commonroad.scenario.scenario import Scenario, ScenarioID
    from commonroad.scenario.state import CustomState, InitialState

    sc = Scenario(0.1, ScenarioID(country_id="ZAM", map_name=name, map_id=1))
    sc.add_objects(LaneletNetwork.create_from_lanelet_list(_junction(arms)))
    for car in cars:
        sc.add_objects(car)
    (p, h) = ARMS[start_arm]
    sx, sy = p[0] - before * math.cos(h), p[1] - before * math.sin(h)
    q, hq = EXIT[goal_arm]
    gx, gy = q[0] + after * math.cos(hq), q[1] + after * math.sin(hq)
    init = InitialState(position=np.array([sx, sy]), orientation=h, velocity=speed, time_step=0,
                        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)
    goal = GoalRegion([CustomState(position=Rectangle(8.0, W, np.array([gx, gy]), hq),
                                   time_step=Interval(0, 400))])
    pps = PlanningProblemSet([PlanningProblem(1, init, goal)])
    path = tmp / f"ZAM_{name}-1_1_T-1.xml"
    CommonRoadFileWriter(sc, pps, "test", "test", "test", set()).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    return path


def _union(path: Path) -> Any:
    from hybrid_planner.convert.commonroad import read_commonroad

    cr, _ = read_commonroad(path)
    return unary_union([Polygon(np.vstack([lt.left_vertices, lt.right_vertices[::-1]]))
                        .buffer(0.02) for lt in cr.lanelet_network.lanelets])


def _old_style_walls(path: Path) -> float:
    """Length of lanelet sides without a neighbour inside the union (round 1's walls)."""
    from hybrid_planner.convert.commonroad import read_commonroad

    cr, _ = read_commonroad(path)
    inner = _union(path).buffer(-0.12)
    sides = [LineString(lt.left_vertices) for lt in cr.lanelet_network.lanelets
             if lt.adj_left is None]
    sides += [LineString(lt.right_vertices) for lt in cr.lanelet_network.lanelets
              if lt.adj_right is None]
    return sum(s.intersection(inner).length for s in sides)


@pytest.mark.parametrize(("arms", "start", "goal"), [("WES", "W", "S"), ("WESN", "S", "W")])
def test_junction_boundaries_follow_the_outline(tmp_path: Path, arms: str, start: str,
                                                goal: str) -> None:
    path = _write(tmp_path, f"Junction{len(arms)}", arms, start, goal)
    # the scene has what made round 1 fail: neighbourless sides across the junction
    assert _old_style_walls(path) > 10.0
    r = convert_commonroad(path)
    s = r.scenario
    assert s.environment == "semistructured" and s.road is not None
    inner = _union(path).buffer(-0.1)
    assert sum(LineString(b).intersection(inner).length for b in s.road_boundaries) < 1e-6
    total = sum(LineString(b).length for b in s.road_boundaries)
    assert total > 50.0  # the outline is there: the kerbs of the arms in the window
    # the reference path turns through the junction on the lanelets, start to goal
    union = _union(path)
    pts = s.ego.path
    assert all(union.distance(Point(q)) < 1e-6 for q in pts)
    assert abs(math.cos(s.ego.goal.yaw - EXIT[goal][1]) - 1.0) < 1e-6
    assert np.hypot(*(pts[0] - [s.ego.pose.x, s.ego.pose.y])) < 1e-9
    assert np.hypot(*(pts[-1] - [s.ego.goal.x, s.ego.goal.y])) < 1e-9
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    assert length > 40.0  # along the route, not the straight chord


def test_recorded_traffic_enters_late_and_colliding_cars_are_left_out(tmp_path: Path) -> None:
    cars = [
        # enters the window from the far end of the east arm after a while
        _straight(101, (ARM - 1.0, H), math.pi, 8.0, 60),
        # two cars that drive through each other in the junction at 2 s
        _straight(102, (-20.0, -H), 0.0, 10.0, 40),
        _straight(103, (-H, 20.0), -math.pi / 2, 10.0, 40),
    ]
    path = _write(tmp_path, "Traffic", "WESN", "S", "W", tuple(cars))
    r = convert_commonroad(path)
    s = r.scenario
    ids = {v.id for v in s.vehicles}
    assert "cr101" in ids and "cr102" not in ids and "cr103" not in ids
    assert any("dynamic obstacle 102 left out: it collides with dynamic obstacle 103" in n
               for n in r.notes)
    late = next(v for v in s.vehicles if v.id == "cr101")
    assert late.appear_s > 0.0 and late.trajectory is not None
    assert late.trajectory[0, 0] == pytest.approx(late.appear_s)
    x0, _y0, x1, _y1 = s.bounds
    fp = late.vehicle.corners(*late.trajectory[0, 1:4])
    assert fp[:, 0].max() <= x1 and fp[:, 0].min() >= x0  # inside the window when it appears
    # the recorded state one step earlier was outside the window
    prev_x = ARM - 1.0 - 8.0 * (round(late.appear_s / 0.1) - 1) * 0.1 + 2.25
    assert prev_x > x1 - 1e-6
    assert any("dynamic obstacle 101 enters the window at" in n for n in r.notes)


@pytest.mark.parametrize("arms", ["WES"])
def test_drive_through_a_junction_writes_a_valid_solution(tmp_path: Path, arms: str,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    from commonroad.common.solution import CommonRoadSolutionReader

    path = _write(tmp_path, "Drive", arms, "W", "S", before=10.0, after=8.0)
    out = tmp_path / "run"
    sol = tmp_path / "solution.xml"
    assert main(["simulate", str(path), "--out", str(out), "--no-animation",
                 "--commonroad-solution", str(sol)]) == 0
    text = capsys.readouterr().out
    assert "reached goal" in text and "vehicle model KS" in text
    assert main(["check-solution", str(path), str(sol)]) == 0
    assert "valid (planning problem 1)" in capsys.readouterr().out
    # the written states are CommonRoad centre positions: the rear axle + b along the heading
    import json

    ego = next(a for a in json.loads((out / "result.json").read_text())["agents"]
               if a["id"] == "ego")["states"]
    states = CommonRoadSolutionReader.open(str(sol)).planning_problem_solutions[0] \
        .trajectory.state_list
    b = COMMONROAD_EGO.center_offset
    _t, x, y, yaw, _v = ego[0]
    assert np.allclose(states[0].position, [x + b * math.cos(yaw), y + b * math.sin(yaw)],
                       atol=1e-6)
    assert states[0].time_step == 0 and states[1].time_step == 1
    # the same drive moved 4 m sideways after its first state: the checker says invalid
    moved = tmp_path / "moved.xml"
    moved.write_text(_shift_positions(sol.read_text(), 0.0, 4.0))
    assert main(["check-solution", str(path), str(moved)]) == 1
    assert "invalid" in capsys.readouterr().out
    # bad input is exit 2 with one line naming the file
    assert main(["check-solution", str(path), str(tmp_path / "none.xml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.xml" in err[0]


def _shift_positions(xml: str, dx: float, dy: float) -> str:
    """Every state's position but the first moved by (dx, dy)."""
    import re

    count = {"x": 0, "y": 0}

    def shift(tag: str, d: float, text: str) -> str:
        def one(m: re.Match[str]) -> str:
            count[tag] += 1
            v = float(m.group(1)) + (d if count[tag] > 1 else 0.0)
            return f"<{tag}>{v}</{tag}>"

        return re.sub(rf"<{tag}>([-0-9.eE+]+)</{tag}>", one, text)

    return shift("y", dy, shift("x", dx, xml))


def test_the_lanes_a_left_turn_crosses_and_the_oncoming_one_goes_first(tmp_path: Path
                                                                       ) -> None:
    """The converter knows the lanes the route crosses in a 4-way junction: turning left from
    the south arm to the west one, the oncoming lane from the north (straight on to the south)
    is crossed and has the right of way; going straight on, nothing has it (no signs)."""
    from hybrid_planner.convert.commonroad import read_commonroad

    left = _write(tmp_path, "Left", "WESN", "S", "W", before=30.0, after=15.0)
    s = convert_commonroad(left).scenario
    cr, _ = read_commonroad(left)
    # the lanelet from the north arm straight on to the south one
    ns = next(lt for lt in cr.lanelet_network.lanelets
              if abs(lt.center_vertices[0, 1] - J) < 1e-6 and abs(lt.center_vertices[-1, 1] + J)
              < 1e-6)
    ns_poly = Polygon(np.vstack([ns.left_vertices, ns.right_vertices[::-1]]))
    centre = LineString(ns.center_vertices)
    oncoming = [c for c in s.ego.crossings
                if Polygon(c.zone).buffer(1e-3).within(ns_poly.buffer(0.01))
                and centre.distance(Point(c.lanes[0][-1])) < 1e-3]
    assert len(oncoming) == 1 and oncoming[0].right_of_way
    lane = LineString(oncoming[0].lanes[0])
    assert lane.length > 40.0  # back through its predecessor, the north arm
    assert lane.coords[-1][1] < lane.coords[0][1]  # southbound, in its direction of travel
    straight = _write(tmp_path, "Straight", "WESN", "S", "N", before=30.0, after=15.0)
    s2 = convert_commonroad(straight).scenario
    assert s2.ego.crossings and not any(c.right_of_way for c in s2.ego.crossings)
    # a turn off the same arm (a sibling of the ego's lanelet) is not a crossing
    for c in s.ego.crossings:
        assert Polygon(c.zone).area > 0.5


def test_a_left_turn_waits_for_the_oncoming_recorded_car(tmp_path: Path) -> None:
    """Closed loop (recorded replay): the ego turns left across the lane of an oncoming car
    that does not react. It stops at the line, lets the car pass, then turns; no contact,
    re-checked on the result's states with shapely footprints."""
    from hybrid_planner.sim.loop import simulate

    car = _straight(201, (-H, 45.0), -math.pi / 2, 7.0, 150)
    path = _write(tmp_path, "LeftCar", "WESN", "S", "W", (car,), before=30.0, after=15.0,
                  speed=6.0)
    s = convert_commonroad(path).scenario
    r = simulate(s, seed=0)
    assert r.outcome == "reached_goal" and r.collision is None
    g, ego = s.ego.vehicle, r.agents[0].states
    other = r.agents[1]
    box = Polygon([(-J, -J), (J, -J), (J, J), (-J, J)])  # the junction
    lane_x = Polygon([(-W, -J), (0.0, -J), (0.0, J), (-W, J)])  # the southbound lane in it
    times = {round(t, 6): k for k, t in enumerate(other.states[:, 0])}
    car_in = []
    for e in ego:
        k = times.get(round(e[0], 6))
        if k is None:
            continue
        o = other.states[k]
        fe = Polygon(g.corners(e[1], e[2], e[3]))
        fo = Polygon(_corners(o, other.length, other.width, other.rear_overhang))
        assert fe.distance(fo) > 0.5
        if fo.intersects(lane_x.intersection(box)):
            car_in.append(e[0])
            assert not fe.intersects(lane_x), e[0]  # the ego is out of the car's lane
    assert car_in
    # it stood before the junction while the car came through, and turned afterwards
    assert ego[ego[:, 0] < car_in[0], 4].min() < 0.05 or ego[
        (ego[:, 0] >= car_in[0]) & (ego[:, 0] <= car_in[-1]), 4].min() < 0.05
    t_turn = next(e[0] for e in ego if Polygon(g.corners(e[1], e[2], e[3])).intersects(lane_x))
    assert t_turn > car_in[-1]
    assert ego[-1, 1] < -J  # out on the west arm


def _corners(row: np.ndarray, length: float, width: float, rear: float) -> np.ndarray:
    from hybrid_planner.geometry import footprint_corners

    return footprint_corners(float(row[1]), float(row[2]), float(row[3]), length, width, rear)
