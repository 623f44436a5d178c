"""The other lane (issue 13 item 5, the ego's side): the lane-entry gate and giving way
(sim/behaviour.py) driven with synthetic observations, and the geometry of sim/lane.py checked
against shapely footprints and hand-computed answers."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from hybrid_planner.control import TrackPath
from hybrid_planner.geometry import OrientedBox
from hybrid_planner.perception import Track
from hybrid_planner.sim.behaviour import (
    Behaviour,
    BehaviourParams,
    BehaviourState,
    Danger,
    LaneView,
    Observation,
    PlanOutcome,
    ReplanReason,
    after_plan,
    behave,
    is_stopped,
    preferred_speed,
)
from hybrid_planner.sim.lane import (
    LaneParams,
    give_way_goals,
    lane_view,
    out_of_lane,
    standing_close,
)
from hybrid_planner.vehicle import VehicleGeometry

P = BehaviourParams()
LP = LaneParams()
GEOM = VehicleGeometry()
# the other lane ahead: entered 2 m ahead, left 12 m ahead
ENTRY = LaneView(leaves_lane=True, entry_ahead_m=2.0, exit_ahead_m=12.0)
MET = LaneView(leaves_lane=True, in_other_lane=True, entry_ahead_m=0.0, exit_ahead_m=6.0,
               conflict=True, traffic_ahead=True)


NO_LANE = LaneView()
CLEAR = Danger()


def obs(t: float = 1.0, lane: LaneView = NO_LANE, s: float = 3.0,
        danger: Danger = CLEAR, traffic: bool = True, settled: bool = True,
        speed: float = 0.0) -> Observation:
    return Observation(t=t, s_m=s, lateral_error_m=0.0, speed_mps=speed, danger=danger,
                       tracks_settled=settled, traffic_in_view=traffic, lane=lane)


# ------------------------------------------------------------------ the lane-entry gate
def test_gate_waits_for_a_gap_before_the_other_lane_and_keeps_its_path() -> None:
    state, action, changes = behave(BehaviourState(), obs(lane=replace(ENTRY, conflict=True)),
                                    P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and action.replan is None
    assert [(c.from_, c.to, c.reason) for c in changes] == [
        (Behaviour.FOLLOW, Behaviour.WAIT_FOR_GAP, "oncoming vehicle: waiting for a gap")]
    assert state.gate_s == pytest.approx(5.0)  # s + entry_ahead: it stops before it
    assert not state.no_path  # the path is kept: no retries, no replans
    # it drives up to the entry, no faster than it can stop there, and not beyond it
    assert preferred_speed(state, 3.0, 2.0, P, gate_speed_mps=0.7) == 0.7
    assert preferred_speed(state, 3.0, 2.0, P, gate_speed_mps=5.0) == 2.0
    # waiting at the gate for a long time plans nothing and never ends the drive
    for k in range(1, 60):
        state, action, _ = behave(state, obs(t=1.0 + 0.2 * k, lane=replace(ENTRY,
                                                                           conflict=True)), P)
        assert action.replan is None and state.mode is Behaviour.WAIT_FOR_GAP
    assert not is_stopped(state, 13.0, 1.0, P)


def test_gate_opens_when_the_gap_comes() -> None:
    state, _, _ = behave(BehaviourState(), obs(lane=replace(ENTRY, conflict=True)), P)
    state, action, changes = behave(state, obs(t=1.2, lane=ENTRY), P)
    assert state.mode is Behaviour.FOLLOW and action.replan is None
    assert changes[-1].reason == "gap in the other lane"
    assert state.gate_s == math.inf
    assert preferred_speed(state, 3.0, 2.0, P) == 2.0


def test_no_gate_without_a_conflict_in_view() -> None:
    state, _, changes = behave(BehaviourState(), obs(lane=ENTRY), P)
    assert state.mode is Behaviour.FOLLOW and changes == () and state.gate_s == math.inf


def test_hidden_lane_waits_then_edges_out_slowly_until_in_view() -> None:
    hidden = replace(ENTRY, visible=False)
    state, _, changes = behave(BehaviourState(), obs(lane=hidden), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and changes[-1].reason == "other lane not in view"
    state, _, _ = behave(state, obs(t=1.0 + P.occlusion_wait_s - 0.2, lane=hidden), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP
    state, _, changes = behave(state, obs(t=1.0 + P.occlusion_wait_s, lane=hidden), P)
    assert state.mode is Behaviour.FOLLOW and state.edging
    assert changes[-1].reason == "other lane still hidden: edging out"
    assert preferred_speed(state, 3.0, 2.0, P) == P.creep_speed_mps
    # edging on into the lane (still hidden): no new gate; in view: the desired speed again
    state, _, changes = behave(state, obs(t=5.0, lane=replace(hidden, entry_ahead_m=0.5)), P)
    assert state.mode is Behaviour.FOLLOW and changes == () and state.edging
    state, _, _ = behave(state, obs(t=5.2, lane=ENTRY), P)
    assert not state.edging and preferred_speed(state, 3.0, 2.0, P) == 2.0


def test_gate_left_once_the_path_no_longer_enters_the_other_lane() -> None:
    state, _, _ = behave(BehaviourState(), obs(lane=replace(ENTRY, conflict=True)), P)
    state, _, changes = behave(state, obs(t=1.2, lane=LaneView()), P)
    assert state.mode is Behaviour.FOLLOW and state.gate_s == math.inf
    assert changes[-1].reason == "lane-entry gate left"


def test_a_new_plan_clears_the_gate() -> None:
    state, _, _ = behave(BehaviourState(), obs(lane=replace(ENTRY, conflict=True)), P)
    state = replace(state, pending=ReplanReason.BLOCKED)
    state, _ = after_plan(state, obs(t=1.2), PlanOutcome(found=True), P)
    assert state.mode is Behaviour.FOLLOW and state.gate_s == math.inf


# ------------------------------------------------------------------ giving way
def test_met_in_the_other_lane_plans_a_give_way_with_reverse() -> None:
    # first in priority after the map, even with the path blocked by the standing vehicle
    _, action, _ = behave(BehaviourState(), obs(lane=MET, danger=Danger(True, True)), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse
    # not before the tracks have settled (moving or not?)
    _, action, _ = behave(BehaviourState(), obs(lane=MET, settled=False), P)
    assert action.replan is None
    # in the other lane without a conflict: drive on
    _, action, _ = behave(BehaviourState(), obs(lane=replace(MET, conflict=False)), P)
    assert action.replan is None


def test_met_while_moving_brakes_first_and_plans_the_give_way_standing() -> None:
    """Regression: a give-way planned from a moving pose was overshot while the ego braked
    for its first cusp, steered for reverse while still rolling on, into the obstacle."""
    state, action, _ = behave(BehaviourState(), obs(lane=MET, speed=1.5), P)
    assert action.replan is None and state.braking_to_give_way
    assert preferred_speed(state, 3.0, 2.0, P) == 0.0
    state, action, _ = behave(state, obs(t=1.2, lane=MET, speed=0.05), P)
    assert action.replan is ReplanReason.GIVE_WAY and not state.braking_to_give_way
    # the conflict gone while braking: drive on
    state, _, _ = behave(BehaviourState(), obs(lane=MET, speed=1.5), P)
    state, _, _ = behave(state, obs(t=1.2, lane=replace(MET, conflict=False), speed=1.0), P)
    assert not state.braking_to_give_way and preferred_speed(state, 3.0, 2.0, P) == 2.0


def test_give_way_is_driven_then_waits_until_the_traffic_has_passed() -> None:
    state, _, _ = behave(BehaviourState(), obs(lane=MET), P)
    state, changes = after_plan(state, obs(lane=MET), PlanOutcome(
        found=True, s_m=0.0, manoeuvre_until_s=4.0, give_way_until_s=4.0), P)
    assert state.mode is Behaviour.MANOEUVRE
    assert changes[-1].reason == "planned a reverse manoeuvre to give way"
    # on the way back: the conflict and the blocked path beyond do not trigger new plans
    state, action, _ = behave(state, obs(t=1.4, s=1.0, lane=MET, danger=Danger(True, True)), P)
    assert action.replan is None and state.mode is Behaviour.MANOEUVRE
    # at its end, back in the own lane: wait at the end for the traffic to pass
    back = LaneView(traffic_ahead=True)
    state, action, changes = behave(state, obs(t=5.0, s=4.0, lane=back,
                                               danger=Danger(True, True)), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and action.replan is None
    assert changes[-1].reason == "gave way: waiting for the traffic to pass"
    assert preferred_speed(state, 4.0, 2.0, P, gate_speed_mps=0.0) == 0.0
    state, action, _ = behave(state, obs(t=7.0, s=4.0, lane=back, danger=Danger(True, True)), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and action.replan is None
    # passed: go on, and plan round the obstacle again at once
    state, action, changes = behave(state, obs(t=7.2, s=4.0, danger=Danger(True, True)), P)
    assert changes[-1].reason == "oncoming traffic passed"
    assert action.replan is ReplanReason.BLOCKED


def test_give_way_wait_is_bounded() -> None:
    state = BehaviourState(mode=Behaviour.WAIT_FOR_GAP, gate_s=4.0, gate_since=5.0,
                           gave_way=True)
    back = LaneView(traffic_ahead=True)
    state, _, _ = behave(state, obs(t=5.0 + P.give_way_hold_s - 0.2, s=4.0, lane=back), P)
    assert state.gave_way
    state, _, changes = behave(state, obs(t=5.0 + P.give_way_hold_s, s=4.0, lane=back), P)
    assert not state.gave_way and changes[-1].reason == "waited long enough"


def test_still_out_of_the_lane_after_the_give_way_gives_way_again() -> None:
    state = BehaviourState(mode=Behaviour.FOLLOW, give_way_until_s=4.0)
    _, action, _ = behave(state, obs(t=5.0, s=4.0, lane=MET), P)
    assert action.replan is ReplanReason.GIVE_WAY


def test_no_give_way_plan_waits_and_retries_giving_way() -> None:
    state, _, _ = behave(BehaviourState(), obs(lane=MET), P)
    state, _ = after_plan(state, obs(lane=MET), PlanOutcome(found=False), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and state.no_path  # stands where it is
    # not "path ahead clear" while the vehicle meets it there
    state, action, _ = behave(state, obs(t=1.2, lane=MET), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and action.replan is None
    _, action, _ = behave(state, obs(t=1.0 + P.retry_period_s, lane=MET), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse


def test_params_validated() -> None:
    with pytest.raises(ValueError, match="give_way_hold_s"):
        BehaviourParams(give_way_hold_s=-1.0)
    with pytest.raises(ValueError, match="ego_speed_factor"):
        LaneParams(ego_speed_factor=0.0)
    with pytest.raises(ValueError, match="ego_speed_factor"):
        LaneParams(ego_speed_factor=1.5)
    with pytest.raises(ValueError, match="clearance_m"):
        LaneParams(clearance_m=-0.1)


# ------------------------------------------------------------------ geometry (sim/lane.py)
REF = TrackPath(np.column_stack([np.linspace(0, 40, 161), np.zeros(161), np.zeros(161)]))
HALF = 1.0  # 2 m lanes: own lane y in [-1, 1], the other lane y in [1, 3]


def _footprint(pose: tuple[float, float, float]) -> Polygon:
    return Polygon(GEOM.corners(*pose))


@pytest.mark.parametrize("dy", [0.0, 0.1, 0.2, 0.3, 0.4, 0.8, -0.4])
def test_out_of_lane_agrees_with_shapely(dy: float) -> None:
    pose = (10.0, dy, 0.05)
    lane = box(-5, -HALF - LP.lane_tolerance_m, 50, HALF + LP.lane_tolerance_m)
    expected = not lane.buffer(1e-9).contains(_footprint(pose))
    got = out_of_lane(np.array([pose]), REF, HALF, GEOM, LP)[0]
    assert got == expected


def _detour() -> tuple[np.ndarray, np.ndarray]:
    """A detour round an obstacle at x = 10..12.5: into the other lane (y = 2) and back."""
    xs = np.arange(0.0, 30.0, 0.25)
    ys = np.interp(xs, [0, 4, 7.5, 15, 18.5, 30], [0, 0, 2, 2, 0, 0])
    yaw = np.arctan2(np.gradient(ys), np.gradient(xs))
    poses = np.column_stack([xs, ys, yaw])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
    return poses, s


def _track(tid: int, x: float, y: float, vx: float, moving: bool = True) -> Track:
    return Track(id=tid, box=OrientedBox((x, y), 3.0, 1.5, math.pi), velocity=(vx, 0.0),
                 speed=abs(vx), is_moving=moving, age_s=2.0, hits=20, time_since_update_s=0.0,
                 points=np.zeros((0, 2)))


def _view(tracks: list[Track], ever: tuple[int, ...] = (), returns: np.ndarray | None = None,
          ego: tuple[float, float, float] = (2.0, 0.0, 0.0), ego_s: float = 2.0,
          reach_m: float = 14.0) -> LaneView:
    poses, s = _detour()
    sel = s <= ego_s + reach_m
    return lane_view(poses[sel], s[sel], ego, ego_s, REF, HALF, GEOM, tracks, set(ever), 2.0,
                     (ego[0], ego[1]), 10.0, math.radians(1.0),
                     np.zeros((0, 2)) if returns is None else returns, LP)


def test_lane_view_finds_entry_and_exit_of_the_other_lane() -> None:
    v = _view([], reach_m=25.0)
    assert v.leaves_lane and not v.in_other_lane and not v.conflict and v.visible
    # independently: the first / last detour pose whose footprint leaves the lane strip
    poses, s = _detour()
    lane = box(-5, -HALF - LP.lane_tolerance_m, 50, HALF + LP.lane_tolerance_m)
    out = [not lane.contains(_footprint(tuple(p))) for p in poses]
    first = out.index(True)
    assert v.entry_ahead_m == pytest.approx(s[first] - 2.0)
    last = len(out) - 1 - out[::-1].index(True)
    assert v.exit_ahead_m == pytest.approx(s[last + 1] - 2.0)
    # the look-ahead ends in the other lane: the stretch lasts at least to its end
    assert _view([]).exit_ahead_m == pytest.approx(s[s <= 16.0][-1] - 2.0)


def test_oncoming_vehicle_close_enough_to_meet_is_a_conflict() -> None:
    # 2 m/s towards the ego from 22 m: it reaches the detour's stretch while the ego is on it
    assert _view([_track(1, 22.0, 2.0, -2.0)]).conflict
    # far away and slow: the ego is back in its lane long before (3 m in ~20 s)
    assert not _view([_track(1, 39.0, 2.0, -0.15)]).conflict
    # going the same way, ahead of the stretch: no conflict
    assert not _view([_track(1, 24.0, 2.0, 2.0)]).conflict
    # a vehicle in its own lane beside the obstacle, not moving: no conflict (not in the way)
    assert not _view([_track(1, 11.0, -0.2, 0.0, moving=False)], ever=(1,)).conflict


def test_standing_vehicle_that_once_moved_in_the_way_is_a_conflict() -> None:
    standing = _track(3, 13.0, 2.0, 0.0, moving=False)
    assert _view([standing], ever=(3,)).conflict
    # a static object never seen moving is the planner's business (an obstacle), not traffic
    assert not _view([standing]).conflict


def test_traffic_ahead_until_it_has_passed() -> None:
    assert _view([_track(1, 22.0, 2.0, -2.0)]).traffic_ahead
    assert not _view([_track(1, -3.0, 2.0, -2.0)], ego=(2.0, 0.0, 0.0)).traffic_ahead


def _scan_returns(boxes: list[tuple[float, float, float, float]],
                  origin: tuple[float, float] = (2.0, 0.0), range_m: float = 10.0
                  ) -> np.ndarray:
    """The LiDAR's returns (sensing/lidar.py, 1 deg bins) of axis-aligned boxes
    (x0, y0, x1, y1) seen from ``origin``."""
    from hybrid_planner.geometry import Pose
    from hybrid_planner.sensing.lidar import LidarParams, scan, world_segments

    polys = [np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) for x0, y0, x1, y1 in boxes]
    return scan(Pose(origin[0], origin[1], 0.0), world_segments(polygons=polys),
                LidarParams(range_m=range_m)).points


def _static(tid: int, x0: float, y0: float, x1: float, y1: float) -> Track:
    """The track of a static object (never seen moving) covering a box."""
    return Track(id=tid, box=OrientedBox((0.5 * (x0 + x1), 0.5 * (y0 + y1)), x1 - x0, y1 - y0,
                                         0.0), velocity=(0.0, 0.0), speed=0.0, is_moving=False,
                 age_s=2.0, hits=20, time_since_update_s=0.0, points=np.zeros((0, 2)))


def test_a_return_in_front_of_the_other_lane_hides_it() -> None:
    # a wall across the road at x = 7, in front of the other lane's stretch: nothing
    # beyond it is seen
    wall = np.column_stack([np.full(41, 7.0), np.linspace(-0.9, 2.95, 41)])
    assert not _view([], returns=wall).visible
    # across the other lane only: the sensor looks past its end, through the own lane, at
    # the near side of a car behind it (a point on the lane's centre line behind it is
    # hidden, but no car is that narrow)
    assert _view([], returns=wall[wall[:, 1] > 1.0]).visible
    # the same returns beyond the stretch and its look-out: it does not matter
    far = np.column_stack([np.full(41, 38.0), np.linspace(-0.9, 2.95, 41)])
    assert _view([], returns=far).visible


def test_a_tracked_box_takes_the_places_of_the_other_lane_it_covers() -> None:
    """Known answer: the wall across the road at x = 7 hides the other lane beyond it; a
    tracked object's box that covers the lane from there on takes every place a car could
    stand unseen, and so does one that leaves a gap shorter than a car (2.5 m: a 3 m car
    there would reach out in front of the wall, its end in view, or into the box); a gap of
    4.5 m does not. Checked independently with shapely: a 3 m x 1.5 m car on the lane's centre
    line fits into that gap, behind the wall and clear of the box."""
    wall = np.column_stack([np.full(41, 7.0), np.linspace(-0.9, 2.95, 41)])
    assert not _view([], returns=wall).visible
    assert _view([_static(5, 7.0, 1.0, 40.0, 3.0)], returns=wall).visible
    assert _view([_static(5, 9.5, 1.0, 40.0, 3.0)], returns=wall).visible
    gap = _static(5, 11.5, 1.0, 40.0, 3.0)
    assert not _view([gap], returns=wall).visible
    car = box(7.8, 1.25, 10.8, 2.75)
    assert not car.intersects(Polygon(gap.box.corners())) and car.bounds[0] > 7.0


# the obstacle the detour passes (x 10..12.5) and a van close ahead of the ego in its lane
VAN = (6.0, -0.9, 12.5, 0.9)


def test_gate_refuses_an_other_lane_hidden_behind_the_obstacle_it_passes() -> None:
    """Known answer, refuse: standing 4 m behind a 6.5 m van in its lane (outer side 0.1 m
    from the lane line), the ego sees only the van's side. A 3 m x 1.5 m car on the other
    lane's centre line with its near end at x = 9.5 (in range) shows the sensor no more than
    its end face beyond y = 1.83 (0.92 m: 1.5 m end face, the rest in the van's shadow)."""
    returns = _scan_returns([VAN])
    assert not _view([_static(9, *VAN)], returns=returns).visible


def test_gate_takes_an_other_lane_with_a_car_parked_in_it_beside_the_path() -> None:
    """Known answer, take (DEU_Dresden-49_2_I-1 at 0.8 s): a car parked in the other lane
    beside where the detour goes out hid that lane's centre line behind and inside itself,
    so the gate waited 3 s and edged out at 0.5 m/s for 4 s, although no vehicle can stand
    inside a parked car and one beyond it would show its near side. Checked independently
    with the LiDAR: a car put anywhere on the other lane within range and clear of the
    parked one gets returns (at least 1 m of its outline in view)."""
    parked = (0.5, 1.4, 4.4, 2.9)  # in the other lane (y 1..3), beside the ego at x = 2
    ahead = (10.0, -0.8, 12.5, 0.8)  # what the detour passes
    returns = _scan_returns([parked, ahead])
    tracks = [_static(8, *parked), _static(9, *ahead)]
    assert _view(tracks, returns=returns).visible
    # independently: every 3 m x 1.5 m car on the other lane's centre line, clear of the
    # parked car and with its near end within 8 m, is seen by the LiDAR (>= 5 returns:
    # about 1 m of outline at 1 deg)
    for x in np.arange(5.0 + 1.5, 10.0, 0.5):
        car = (x - 1.5, 1.25, x + 1.5, 2.75)
        pts = _scan_returns([parked, ahead, car])
        on_car = ((pts[:, 0] >= car[0] - 1e-6) & (pts[:, 0] <= car[2] + 1e-6)
                  & (pts[:, 1] >= car[1] - 1e-6) & (pts[:, 1] <= car[3] + 1e-6))
        assert on_car.sum() >= 5, x
    # the old test point, the lane's centre line, is hidden inside and behind the parked car
    from hybrid_planner.sim.lane import _hidden

    q = np.column_stack([np.arange(3.0, 5.0, 0.5), np.full(4, 2.0)])
    assert _hidden(q, (2.0, 0.0), returns, math.radians(1.0), LP.occlusion_margin_m).any()


def test_in_the_other_lane_now() -> None:
    poses, s = _detour()
    k = int(np.searchsorted(poses[:, 0], 10.0))
    v = _view([_track(1, 20.0, 2.0, -1.0)], ego=tuple(poses[k]), ego_s=float(s[k]))
    assert v.in_other_lane and v.entry_ahead_m == 0.0 and v.conflict


def test_give_way_goals_behind_the_obstacle_or_ahead_once_past() -> None:
    obstacle = np.array([[x, y] for x in np.linspace(10.0, 12.5, 11)
                         for y in (-0.7, 0.7)])
    front = GEOM.length - GEOM.rear_overhang
    goals = give_way_goals(REF, 11.0, obstacle, HALF, GEOM, 12.0, LP)
    s_goals = [s for _, s in goals]
    behind = 10.0 - front - 0.5
    assert s_goals[:3] == pytest.approx([behind - 1.5, behind - 3.0, behind])
    # every goal pose's footprint is clear of the obstacle and inside the own lane
    obst = Polygon([(10, -0.7), (12.5, -0.7), (12.5, 0.7), (10, 0.7)])
    lane = box(-5, -HALF, 50, HALF)
    for pose, _ in goals:
        fp = _footprint((pose.x, pose.y, pose.yaw))
        assert not fp.intersects(obst) and lane.contains(fp)
    # with the rear axle already past the obstacle: ahead of it first
    goals = give_way_goals(REF, 13.0, obstacle, HALF, GEOM, 12.0, LP)
    assert goals[0][1] == pytest.approx(12.5 + GEOM.rear_overhang + 0.5)


# ------------------------------------------------------------------ each waiting for the other
STALLED = replace(ENTRY, conflict=True, conflict_standing=True, traffic_ahead=True)


def test_standing_vehicle_in_conflict_is_reported_as_standing() -> None:
    standing = _track(3, 13.0, 2.0, 0.0, moving=False)
    v = _view([standing], ever=(3,))
    assert v.conflict and v.conflict_standing
    v = _view([_track(1, 22.0, 2.0, -2.0)])
    assert v.conflict and not v.conflict_standing  # it comes: wait for it
    # one standing, one coming: not every vehicle in conflict waits
    v = _view([standing, _track(1, 22.0, 2.0, -2.0)], ever=(3,))
    assert v.conflict and not v.conflict_standing


def test_regression_gate_wait_for_a_vehicle_that_waits_too_gives_way() -> None:
    """semistructured-s913577-0009 / -0013: the ego stood at the lane-entry gate, its nose
    0.04-0.1 m over the lane line; the oncoming B-ORCA car stopped beside it (0.33-0.38 m
    between them: too little for its discs) and each waited for the other until the end. Once
    both stand for stalled_give_way_s the ego gives way, reverse allowed, back along its lane."""
    state, action, _ = behave(BehaviourState(still_since=1.0),
                              obs(t=1.0, lane=replace(STALLED, conflict_standing=False)), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and action.replan is None
    # the vehicle comes on: wait at the gate, however long
    for k in range(1, 30):
        state, action, _ = behave(state, obs(t=1.0 + 0.2 * k,
                                             lane=replace(STALLED, conflict_standing=False)), P)
        assert action.replan is None and state.mode is Behaviour.WAIT_FOR_GAP
    # it stops too: not at once ...
    state2 = replace(state, still_since=10.0)
    _, action, _ = behave(state2, obs(t=10.0 + P.stalled_give_way_s - 0.2, lane=STALLED), P)
    assert action.replan is None
    # ... but once the ego has stood stalled_give_way_s
    state, action, _ = behave(state, obs(t=7.0, lane=STALLED), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse
    # the give-way is found: driven, then the ego waits for the traffic to pass
    state, changes = after_plan(state, obs(t=7.0, lane=STALLED), PlanOutcome(
        found=True, s_m=0.0, manoeuvre_until_s=1.5, give_way_until_s=1.5), P)
    assert state.mode is Behaviour.MANOEUVRE and state.gate_s == math.inf
    assert changes[-1].reason == "planned a reverse manoeuvre to give way"


def test_regression_give_way_planned_after_standing_is_driven_before_it_is_done() -> None:
    """The give-way counted as done at once when the ego had stood >= reverse_after_s before
    it was planned (it had waited at the gate): standing counts from the plan on."""
    state = BehaviourState(mode=Behaviour.WAIT_FOR_GAP, still_since=2.0)
    state = replace(state, pending=ReplanReason.GIVE_WAY)
    state, _ = after_plan(state, obs(t=8.0, lane=STALLED), PlanOutcome(
        found=True, s_m=0.0, manoeuvre_until_s=1.5, give_way_until_s=1.5), P)
    # 0.2 s later, still standing (the tracker has not got going): not done
    state, _, changes = behave(state, obs(t=8.2, s=0.0, lane=LaneView(traffic_ahead=True)), P)
    assert state.mode is Behaviour.MANOEUVRE and not state.gave_way and changes == ()
    # standing on it reverse_after_s after the plan: done (a cusp stop a little short)
    state, _, changes = behave(state, obs(t=8.0 + P.reverse_after_s, s=0.5,
                                          lane=LaneView(traffic_ahead=True)), P)
    assert state.gave_way and changes[-1].reason == "gave way: waiting for the traffic to pass"


def test_regression_failed_way_round_traffic_keeps_the_gate() -> None:
    """A failed `traffic` plan ended the gate's wait: FOLLOW ('path ahead clear'), YIELD and
    back to WAIT_FOR_GAP one period later, every few seconds (0009 / 0013)."""
    state, _, _ = behave(BehaviourState(), obs(lane=replace(ENTRY, conflict=True)), P)
    gate = state.gate_s
    state = replace(state, pending=ReplanReason.TRAFFIC)
    state, changes = after_plan(state, obs(t=4.0, lane=replace(ENTRY, conflict=True)),
                                PlanOutcome(found=False), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and state.gate_s == gate and changes == ()
    state, _, changes = behave(state, obs(t=4.2, lane=replace(ENTRY, conflict=True),
                                          danger=Danger(by_traffic=True)), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and changes == () and not state.no_path


def test_give_way_goals_from_the_gate_are_behind_the_ego_on_the_reference() -> None:
    obstacle = np.array([[x, y] for x in np.linspace(10.0, 12.5, 11) for y in (-0.7, 0.7)])
    goals = give_way_goals(REF, 6.0, obstacle, HALF, GEOM, 12.0, LP, in_lane=True)
    assert [s for _, s in goals] == pytest.approx([6.0 - LP.give_way_step_m,
                                                   6.0 - 2 * LP.give_way_step_m])
    lane = box(-5, -HALF, 50, HALF)
    for pose, _ in goals:
        assert lane.contains(_footprint((pose.x, pose.y, pose.yaw)))
        # beyond the planner's goal tolerance (0.5 m) of where the ego stands: a real move
        assert math.hypot(pose.x - 6.0, pose.y) > 0.5
    # none before the start of the reference
    assert [s for _, s in give_way_goals(REF, 2.0, obstacle, HALF, GEOM, 12.0, LP,
                                         in_lane=True)] == pytest.approx([0.5])


def test_regression_no_path_beside_a_standing_vehicle_gives_way() -> None:
    """semistructured-s147535-0031: after a give-way that ended with the nose at the lane
    line, every plan failed (the oncoming car had stopped beside the ego, 0.37 m away, in the
    only way round the obstacle) and the path followed no longer entered the other lane: the
    gate's stalled test never fired, and both stood for 28 s. A vehicle that once moved
    standing close beside the ego is the same deadlock."""
    beside = LaneView(traffic_ahead=True, standing_close=True)
    stuck = BehaviourState(mode=Behaviour.WAIT_FOR_GAP, still_since=4.0, last_try_t=5.0)
    _, action, _ = behave(stuck, obs(t=4.0 + P.stalled_give_way_s - 0.2, lane=beside), P)
    assert action.replan is not ReplanReason.GIVE_WAY
    _, action, _ = behave(stuck, obs(t=6.2, lane=beside), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse
    # a vehicle that moves, or one standing farther off: no give-way
    _, action, _ = behave(stuck, obs(t=6.2, lane=LaneView(traffic_ahead=True)), P)
    assert action.replan is not ReplanReason.GIVE_WAY


def test_standing_close_is_a_vehicle_that_once_moved_standing_beside_the_ego_now() -> None:
    ego = (2.0, 0.0, 0.0)  # footprint x 1.5..4.5, y -0.75..0.75
    beside = _track(3, 3.0, 0.75 + 0.37 + 0.75, 0.0, moving=False)  # 0.37 m to the side
    assert _view([beside], ever=(3,), ego=ego).standing_close
    assert not _view([beside], ego=ego).standing_close  # never moved: an obstacle
    far = _track(3, 3.0, 0.75 + 1.5 + 0.75, 0.0, moving=False)  # 1.5 m to the side
    assert not _view([far], ever=(3,), ego=ego).standing_close
    moving = _track(3, 3.0, 0.75 + 0.37 + 0.75, 1.0, moving=True)
    assert not _view([moving], ever=(3,), ego=ego).standing_close


def test_standing_close_off_a_road_is_the_same_test_and_the_give_way_goals_are_the_trail() -> None:
    """Off a road (no lane) the loop asks ``standing_close`` itself (the behaviour layer's
    ``vehicle_standing_close``); a give-way there goes to poses of the ego's own trail,
    3 m, 4.5 m and 1.5 m back along it (ClosedLoop.trail_goals)."""
    from hybrid_planner.scenario.generate import generate_scenario
    from hybrid_planner.sim.loop import ClosedLoop

    ego = (2.0, 0.0, 0.0)
    beside = _track(3, 3.0, 0.75 + 0.37 + 0.75, 0.0, moving=False)
    far = _track(3, 3.0, 0.75 + 1.5 + 0.75, 0.0, moving=False)
    assert standing_close(ego, GEOM, [beside], {3}, LP)
    assert not standing_close(ego, GEOM, [beside], set(), LP)
    assert not standing_close(ego, GEOM, [far], {3}, LP)

    loop = ClosedLoop(generate_scenario("unstructured", 5, 0), 0)
    # a trail along y = 2 at x = 0.0, 0.1, ... 8.0, standing at its end for a while, yaw 0
    rows = [[0.1 * k, 0.1 * k, 2.0, 0.0, 1.0] for k in range(81)]
    rows += [[8.1 + 0.1 * k, 8.0, 2.0, 0.0, 0.0] for k in range(10)]
    loop.rows["ego"] = rows
    goals = loop.trail_goals()
    assert [d for _, d in goals] == [3.0, 4.5, 1.5]
    for goal, d in goals:
        assert goal.x == pytest.approx(8.0 - d, abs=0.1 + 1e-9) and goal.y == 2.0
        assert goal.yaw == 0.0
    # a trail shorter than a goal's distance gives no goal that far
    loop.rows["ego"] = rows[-30:]
    assert [d for _, d in loop.trail_goals()] == [1.5]


# ------------------------------------------------------------------ who is a conflict
def test_gate_takes_the_stretch_with_a_car_following_in_the_own_lane() -> None:
    """Known answer, take (USA_Peach-4_8_T-1 at 2.0-4.6 s): the recorded car following the
    ego in its lane at 2.3 m/s, predicted straight on, reached the detour's stretch within
    the slack; the gate waited with it closing in behind, then backed out of the other lane
    towards it. A car behind in the own lane, driving the same way (or standing), follows
    the ego: no conflict. A car coming from behind in the OTHER lane (overtaking the ego)
    still is one, and so is an oncoming car."""
    follower = Track(id=4, box=OrientedBox((-3.0, 0.0), 3.0, 1.5, 0.0), velocity=(2.3, 0.0),
                     speed=2.3, is_moving=True, age_s=2.0, hits=20, time_since_update_s=0.0,
                     points=np.zeros((0, 2)))
    assert not _view([follower]).conflict
    standing = replace(follower, velocity=(0.0, 0.0), speed=0.0, is_moving=False)
    assert not _view([standing], ever=(4,)).conflict
    overtaking = replace(follower, box=OrientedBox((-3.0, 2.0), 3.0, 1.5, 0.0),
                         velocity=(3.0, 0.0), speed=3.0)
    assert _view([overtaking]).conflict
    assert _view([follower, _track(1, 22.0, 2.0, -2.0)]).conflict
    # independently: the follower, predicted at constant velocity, does come within the
    # clearance of the ego's footprint on the stretch within the slack (it would have been
    # a conflict had it not been recognised as following)
    poses, s = _detour()
    first = int(np.argmax(out_of_lane(poses, REF, HALF, GEOM, LP)))
    t_first = (s[first] - 2.0) / (LP.ego_speed_factor * 2.0)
    ego_fp = _footprint(tuple(poses[first]))
    fol = [box(-4.5 + 2.3 * t, -0.75, -1.5 + 2.3 * t, 0.75)
           for t in np.arange(t_first - LP.slack_s, t_first + LP.slack_s, 0.05)]
    assert min(ego_fp.distance(f) for f in fol) < LP.clearance_m


def test_the_own_lane_follows_the_reference_round_a_tight_turn() -> None:
    """USA_Peach-4_8_T-1: a left turn of ~6 m radius on the reference itself took the outer
    front corner of a 4.5 m car 1.7 m off the reference, more than half the 3.1 m lane: the
    gate saw the ego's own turn as entering the other lane. Following the reference never
    leaves the own lane; a pose 1 m out of it towards the other side does."""
    r = 6.0
    a = np.linspace(0.0, math.pi / 2, 60)
    straight = np.column_stack([np.linspace(-10, 0, 40, endpoint=False), np.full(40, -r)])
    arc = np.column_stack([r * np.sin(a), -r * np.cos(a)])
    after = np.column_stack([np.full(40, r), np.linspace(0, 10, 41)[1:]])
    pts = np.concatenate([straight, arc, after])
    yaw = np.arctan2(np.gradient(pts[:, 1]), np.gradient(pts[:, 0]))
    ref = TrackPath(np.column_stack([pts, yaw]))
    car = VehicleGeometry(length=4.5, width=1.6, wheelbase=2.6, rear_overhang=0.8)
    half = 1.55
    on_ref = np.column_stack([pts, yaw])
    assert not out_of_lane(on_ref, ref, half, car, LP).any()
    # the strip of half the lane width alone would not hold the footprint in the turn
    corners = np.concatenate([car.corners(*p) for p in on_ref[40:100]])
    from shapely.geometry import LineString, Point

    line = LineString(pts)
    assert max(line.distance(Point(c)) for c in corners) > half + LP.lane_tolerance_m
    # 1 m towards the outside of the turn, or to the inside, on the straight before it: out
    normal = np.column_stack([-np.sin(yaw), np.cos(yaw)])
    for sign in (1.0, -1.0):
        moved = on_ref.copy()
        moved[:, :2] += sign * 1.0 * normal
        assert out_of_lane(moved[:30], ref, half, car, LP).all()
    # independently (shapely): a footprint inside the union of the lane strip and the
    # footprints swept along the reference (grown by the tolerance) is never out
    from shapely import unary_union

    swept = unary_union([line.buffer(half), *[Polygon(car.corners(*p)) for p in on_ref]])
    for k in range(45, 95, 5):
        for d in (0.2, -0.2):
            pose = on_ref[k] + np.array([d * normal[k, 0], d * normal[k, 1], 0.0])
            fp = Polygon(car.corners(*pose))
            if swept.buffer(LP.lane_tolerance_m - 0.02).contains(fp):
                assert not out_of_lane(pose[None, :], ref, half, car, LP)[0], (k, d)


# ------------------------------------------------------------------ the CommonRoad scenes
_GATE_WAITS = {"other lane not in view", "oncoming vehicle: waiting for a gap",
               "other lane still hidden: edging out"}


@pytest.mark.slow
@pytest.mark.parametrize(("name", "by_t", "x_past"), [
    # through the left turn (heading -x after it) by 7 s (main ad7156d: gate 2.0-4.6 s,
    # then backed out towards its follower until 11.8 s)
    ("USA_Peach-4_8_T-1.xml", 7.0, -6.0),
])
def test_regression_commonroad_gate_waits_for_nothing_there(name: str, by_t: float,
                                                             x_past: float) -> None:
    """USA_Peach-4_8_T-1 (issue 14's goal regions): the gate took the tight left turn on the
    ego's own reference for a lane change and the car following it for a conflict. Now the
    ego never waits at the gate nor gives way there; checked from the result's states with
    shapely footprints. (DEU_Dresden-49_2_I-1, whose gate waited for a parked car's own
    place, no longer has parked cars: its vehicles drive on since the converter's 36e1a6b;
    that case is test_gate_takes_an_other_lane_with_a_car_parked_in_it_beside_the_path.)"""
    pytest.importorskip("commonroad")
    pytest.importorskip("commonroad_route_planner")
    from hybrid_planner.convert.commonroad import convert_commonroad
    from hybrid_planner.sim.loop import simulate

    from .test_commonroad_closed_loop import recheck

    cr = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "commonroad"
    s = convert_commonroad(cr / name).scenario
    r = simulate(s, seed=0)
    assert not {b.reason for b in r.behaviour} & _GATE_WAITS
    assert not [p for p in r.plans if p.reason == "give_way"]
    assert r.collision is None
    assert recheck(s, r) > 0.0
    ego = r.agents[0]
    g = s.ego.vehicle
    statics = [Polygon(o.polygon) for o in s.static_obstacles]
    for row in ego.states[::5]:
        fp = Polygon(g.corners(row[1], row[2], row[3]))
        assert all(not fp.intersects(o) for o in statics), row
    k = int(np.searchsorted(ego.states[:, 0], by_t))
    assert ego.states[k, 1] < x_past, ego.states[k]
