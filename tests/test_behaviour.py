"""The behaviour layer of the closed loop (sim/behaviour.py), driven with synthetic
observations: every transition, the replan reasons and their rate limits, the speeds it asks
for, the margin ladder, and the regression tests of closed-loop bugs fixed before."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hybrid_planner.geometry import OrientedBox, Pose
from hybrid_planner.perception import Track
from hybrid_planner.planning import PlannerParams, PlanningProblem, warm_up
from hybrid_planner.sim.behaviour import (
    Behaviour,
    BehaviourParams,
    BehaviourState,
    Danger,
    LaneView,
    Observation,
    PlanOutcome,
    ReplanReason,
    after_control,
    after_plan,
    behave,
    is_stopped,
    preferred_speed,
)
from hybrid_planner.sim.danger import (
    DangerParams,
    assess,
    contact_ahead,
    first_contact_s,
    points_in_swept_footprint,
    sample_polylines,
    stopping_speed,
)
from hybrid_planner.sim.ladder import LadderParams, MarginLadder
from hybrid_planner.sim.loop import SimParams
from hybrid_planner.sim.result import Outcome, SimResult, direction_changes
from hybrid_planner.vehicle import VehicleGeometry

P = BehaviourParams()
CLEAR = Danger()
BLOCKED_SOFT = Danger(blocked=True, hard=False)  # a return only within the margin
BLOCKED_HARD = Danger(blocked=True, hard=True)
TRAFFIC = Danger(by_traffic=True)


def obs(t: float = 1.0, danger: Danger = CLEAR, settled: bool = True, lateral: float = 0.0,
        s: float = 3.0, traffic: bool = False) -> Observation:
    return Observation(t=t, s_m=s, lateral_error_m=lateral, speed_mps=1.0, danger=danger,
                       tracks_settled=settled, traffic_in_view=traffic)


def test_clear_path_keeps_following_without_a_plan() -> None:
    state, action, changes = behave(BehaviourState(), obs(), P)
    assert state.mode is Behaviour.FOLLOW and action.replan is None and changes == ()
    assert preferred_speed(state, 3.0, 2.0, P) == 2.0


def test_blocked_path_asks_for_a_plan_and_a_found_plan_follows_it() -> None:
    state, action, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)
    assert action.replan is ReplanReason.BLOCKED
    assert state.last_try_t == 1.0
    state, changes = after_plan(state, obs(danger=BLOCKED_HARD), PlanOutcome(found=True), P)
    assert state.mode is Behaviour.FOLLOW and changes == ()
    assert preferred_speed(state, 3.0, 2.0, P) == 2.0


def test_regression_creep_along_a_path_blocked_only_within_the_margin() -> None:
    """A return inside the danger margin but outside the footprint itself: the path is still
    free. When no better plan exists, the ego creeps along it (it used to stand for good)
    and keeps re-planning; a return inside the footprint stops it instead."""
    state, action, _ = behave(BehaviourState(), obs(danger=BLOCKED_SOFT), P)
    assert action.replan is ReplanReason.BLOCKED
    state, changes = after_plan(state, obs(danger=BLOCKED_SOFT), PlanOutcome(found=False), P)
    assert state.mode is Behaviour.CREEP
    assert [(c.from_, c.to) for c in changes] == [(Behaviour.FOLLOW, Behaviour.CREEP)]
    assert preferred_speed(state, 3.0, 2.0, P) == P.creep_speed_mps
    # re-planned at the retry rate, not every period
    _, action, _ = behave(state, obs(t=1.2, danger=BLOCKED_SOFT), P)
    assert action.replan is None
    _, action, _ = behave(state, obs(t=1.0 + P.retry_period_s, danger=BLOCKED_SOFT), P)
    assert action.replan is ReplanReason.BLOCKED
    # inside the footprint: blocked for real, brake to a stop
    hard, _, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)
    hard, _ = after_plan(hard, obs(danger=BLOCKED_HARD), PlanOutcome(found=False), P)
    assert hard.mode is Behaviour.SAFE_STOP and preferred_speed(hard, 3.0, 2.0, P) == 0.0


def test_regression_an_occupied_goal_is_waited_for_never_a_stop() -> None:
    """unstructured-s429594-0017: a vehicle that stopped on the goal, tracked anew and too
    slow to count as moving, looked static; every plan was INVALID_GOAL and the drive ended
    ``stopped`` 1 m short. An occupied goal is no proof that no way exists: wait (at the
    waiting rate), never ``stopped``; a plan found later drives on."""
    state, action, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)
    assert action.replan is ReplanReason.BLOCKED
    state, changes = after_plan(state, obs(danger=BLOCKED_HARD),
                                PlanOutcome(found=False, goal_occupied=True), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP and state.no_path
    assert [c.reason for c in changes] == ["goal occupied: waiting"]
    assert preferred_speed(state, 3.0, 2.0, P) == 0.0
    assert not is_stopped(state, 1.0 + 5 * P.stopped_after_s, 1.0, P)
    # (without the goal occupied, the same failure is a safe stop that ends the drive)
    stop, _ = after_plan(behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)[0],
                         obs(danger=BLOCKED_HARD), PlanOutcome(found=False), P)
    assert stop.mode is Behaviour.SAFE_STOP
    assert is_stopped(stop, 1.0 + P.stopped_after_s, 1.0, P)
    # re-planned while it waits; a plan found drives on
    t = 1.0 + P.retry_period_s
    state, action, _ = behave(state, obs(t=t, danger=BLOCKED_HARD), P)
    assert action.replan is not None
    state, _ = after_plan(state, obs(t=t, danger=BLOCKED_HARD), PlanOutcome(found=True), P)
    assert state.mode is Behaviour.FOLLOW


def test_regression_waiting_off_road_beside_a_standing_vehicle_gives_way() -> None:
    """unstructured-s20261224-0049: the ego waited for its goal, on which a B-ORCA car stood;
    the car stood because the standing ego blocked its way, 0.7 m away: each waited for the
    other until the time ran out. Off a road, standing without a plan for
    stalled_give_way_s beside a vehicle that once moved and stands too, the ego gives way
    (reverse allowed); not before, not while it has a path, not with nobody close."""
    waiting = BehaviourState(mode=Behaviour.WAIT_FOR_GAP, since_t=0.0, still_since=0.0,
                             last_try_t=0.0)
    assert waiting.no_path

    def close(t: float) -> Observation:
        return replace(obs(t=t, danger=BLOCKED_HARD, traffic=True), speed_mps=0.0,
                       vehicle_standing_close=True)

    early = P.stalled_give_way_s - 0.2
    _, action, _ = behave(waiting, close(early), P)
    assert action.replan is not ReplanReason.GIVE_WAY
    t = P.stalled_give_way_s + P.wait_retry_period_s
    state, action, _ = behave(waiting, close(t), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse
    state, changes = after_plan(state, close(t), PlanOutcome(found=True, give_way_until_s=3.0),
                                P)
    assert state.mode is Behaviour.FOLLOW and state.give_way_until_s == 3.0
    assert [c.reason for c in changes] == ["giving way: out of the traffic's way"]
    # nobody close, or a path kept (yielding on it): no give-way
    _, action, _ = behave(waiting, replace(close(t), vehicle_standing_close=False), P)
    assert action.replan is not ReplanReason.GIVE_WAY
    yielding = replace(waiting, mode=Behaviour.YIELD)
    _, action, _ = behave(yielding, replace(close(t), danger=TRAFFIC), P)
    assert action.replan is not ReplanReason.GIVE_WAY


def test_regression_waiting_for_the_goal_beside_what_stands_on_it_gives_way() -> None:
    """unstructured-s429594-0076: a B-ORCA car stood on the goal, tracked anew there and too
    slow to count as moving (so not known as a vehicle), 0.7-1 m from the ego that waited for
    the goal in its way: each waited for the other. Waiting for an occupied goal
    (``goal_wait``, set by a plan that found it occupied) with what stands on it close to the
    ego, the ego gives way too; a plan found ends the goal wait."""
    t0 = 1.0
    state, _, _ = behave(BehaviourState(still_since=0.0), obs(t=t0, danger=BLOCKED_HARD), P)
    state, _ = after_plan(state, obs(t=t0, danger=BLOCKED_HARD),
                          PlanOutcome(found=False, goal_occupied=True), P)
    assert state.goal_wait and state.no_path

    def occ(t: float, close: bool = True) -> Observation:
        return replace(obs(t=t, danger=BLOCKED_HARD), speed_mps=0.0, goal_occupant_close=close)

    t = t0 + max(P.stalled_give_way_s, P.wait_retry_period_s) + 0.1
    _, action, _ = behave(state, occ(t), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse
    _, action, _ = behave(state, occ(t, close=False), P)  # nothing close: keep waiting
    assert action.replan is not ReplanReason.GIVE_WAY
    # waiting for another reason (no goal occupied): an object close is no reason
    other, _ = after_plan(behave(BehaviourState(still_since=0.0), obs(t=t0, danger=BLOCKED_HARD,
                                                                     traffic=True), P)[0],
                          obs(t=t0, danger=BLOCKED_HARD, traffic=True), PlanOutcome(found=False),
                          P)
    assert other.no_path and not other.goal_wait
    _, action, _ = behave(other, occ(t), P)
    assert action.replan is not ReplanReason.GIVE_WAY
    found, _ = after_plan(replace(state, pending=ReplanReason.RETRY), occ(t),
                          PlanOutcome(found=True), P)
    assert not found.goal_wait


def test_creep_ends_when_the_path_clears() -> None:
    state = BehaviourState(mode=Behaviour.CREEP, last_try_t=0.0)
    state, action, changes = behave(state, obs(t=2.0), P)
    assert state.mode is Behaviour.FOLLOW and action.replan is None
    assert changes[0].reason == "path ahead clear"


def test_regression_no_plan_until_new_tracks_have_settled() -> None:
    """A plan waits until every new track nearby is track_settle_s old (a crossing car not
    yet known to move was planned in front of)."""
    _, action, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD, settled=False), P)
    assert action.replan is None
    _, action, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD, settled=True), P)
    assert action.replan is ReplanReason.BLOCKED


def test_traffic_on_the_path_yields_then_looks_for_a_way_round() -> None:
    state, action, changes = behave(BehaviourState(), obs(t=1.0, danger=TRAFFIC), P)
    assert state.mode is Behaviour.YIELD and action.replan is None
    assert changes[0].reason == "traffic on the path"
    state, action, _ = behave(state, obs(t=1.0 + P.yield_before_replan_s - 0.2,
                                         danger=TRAFFIC), P)
    assert action.replan is None
    t = 1.0 + P.yield_before_replan_s
    state, action, _ = behave(state, obs(t=t, danger=TRAFFIC), P)
    assert action.replan is ReplanReason.TRAFFIC
    # a long way round is refused: yield again for the full time
    state, _ = after_plan(state, obs(t=t, danger=TRAFFIC),
                          PlanOutcome(found=True, refused=True), P)
    assert state.mode is Behaviour.YIELD and state.traffic_block_since == t
    state, action, changes = behave(state, obs(t=t + 0.2), P)
    assert state.mode is Behaviour.FOLLOW and changes[0].reason == "traffic cleared"


def test_deviation_replans() -> None:
    _, action, _ = behave(BehaviourState(), obs(lateral=P.deviation_replan_m + 0.1), P)
    assert action.replan is ReplanReason.DEVIATION


def test_held_before_an_object_replans_as_stuck() -> None:
    state = after_control(BehaviourState(), 1.0, standing=True, held_by_object=True)
    assert state.held_since == 1.0 and state.still_since == 1.0
    _, action, _ = behave(state, obs(t=1.0 + P.stuck_replan_s - 0.2), P)
    assert action.replan is None
    _, action, _ = behave(state, obs(t=1.0 + P.stuck_replan_s), P)
    assert action.replan is ReplanReason.STUCK
    # with reverse allowed: the way out of a stop close against what it faces (regression,
    # unstructured-s777013-0041: every forward-only stuck plan failed for 26 s)
    assert action.reverse
    moving = after_control(state, 2.0, standing=False, held_by_object=False)
    assert moving.held_since is None and moving.still_since is None


def test_thin_plan_is_a_slow_manoeuvre_through_its_tight_start() -> None:
    state, _, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)
    state, _ = after_plan(state, obs(danger=BLOCKED_HARD),
                          PlanOutcome(found=True, thin=True, s_m=1.0), P)
    assert state.mode is Behaviour.MANOEUVRE
    assert preferred_speed(state, 1.0 + P.thin_slow_m - 0.1, 2.0, P) == P.creep_speed_mps
    assert preferred_speed(state, 1.0 + P.thin_slow_m + 0.1, 2.0, P) == 2.0
    state, _, changes = behave(state, obs(t=2.0, s=1.0 + P.thin_slow_m), P)
    assert state.mode is Behaviour.FOLLOW and changes[0].reason == "manoeuvre done"


def test_no_plan_with_traffic_in_view_waits_and_never_ends_stopped() -> None:
    state, _, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD, traffic=True), P)
    state, _ = after_plan(state, obs(danger=BLOCKED_HARD, traffic=True),
                          PlanOutcome(found=False), P)
    assert state.mode is Behaviour.WAIT_FOR_GAP
    assert preferred_speed(state, 3.0, 2.0, P) == 0.0
    assert not is_stopped(state, 100.0, 1.0, P)
    # it keeps re-planning at the retry rate while it waits
    _, action, _ = behave(state, obs(t=1.0 + P.retry_period_s, danger=BLOCKED_HARD,
                                     traffic=True), P)
    assert action.replan is ReplanReason.BLOCKED
    # the path it stands on stays without a plan even when the check sees it clear (what
    # blocked it may be out of view): it retries rather than drive on
    state2, action, _ = behave(state, obs(t=1.0 + P.retry_period_s, traffic=True), P)
    assert action.replan is ReplanReason.RETRY and state2.mode is Behaviour.WAIT_FOR_GAP
    state2, changes = after_plan(state2, obs(t=1.5, traffic=True), PlanOutcome(found=True), P)
    assert state2.mode is Behaviour.FOLLOW and changes[0].to is Behaviour.FOLLOW


def test_no_plan_with_nothing_moving_is_a_safe_stop_that_ends_stopped() -> None:
    state, _, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)
    state, changes = after_plan(state, obs(danger=BLOCKED_HARD), PlanOutcome(found=False), P)
    assert state.mode is Behaviour.SAFE_STOP and changes[0].reason == "no plan"
    _, action, _ = behave(state, obs(t=1.2), P)
    assert action.replan is None  # not before the retry period
    _, action, _ = behave(state, obs(t=1.0 + P.retry_period_s, danger=BLOCKED_HARD), P)
    assert action.replan is ReplanReason.BLOCKED
    _, action, _ = behave(state, obs(t=1.0 + P.retry_period_s), P)
    assert action.replan is ReplanReason.RETRY
    assert not is_stopped(state, 1.0 + P.stopped_after_s - 0.1, 1.0, P)
    assert is_stopped(state, 1.0 + P.stopped_after_s, 1.0, P)


def test_a_failed_retry_keeps_the_stop() -> None:
    st = BehaviourState(mode=Behaviour.SAFE_STOP, since_t=1.0, last_try_t=1.0)
    st2, action, _ = behave(st, obs(t=1.6, danger=BLOCKED_HARD), P)
    assert action.replan is ReplanReason.BLOCKED
    st3, changes = after_plan(st2, obs(t=1.6, danger=BLOCKED_HARD), PlanOutcome(found=False), P)
    assert st3.mode is Behaviour.SAFE_STOP and changes == () and st3.since_t == 1.0


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="creep_speed_mps"):
        BehaviourParams(creep_speed_mps=0.0)
    with pytest.raises(ValueError, match="hard_margin_m"):
        DangerParams(hard_margin_m=0.05, block_margin_m=0.05)
    with pytest.raises(ValueError, match="fallback_margin_m"):
        LadderParams(fallback_margin_m=0.2, degraded_margin_m=0.15)
    with pytest.raises(ValueError, match="must be < the planner's safety_margin_m"):
        MarginLadder(PlannerParams().replace(safety_margin_m=0.1), LadderParams())
    with pytest.raises(ValueError, match="fallback_margin_m"):
        SimParams(ladder=LadderParams(fallback_margin_m=0.01),
                  danger=DangerParams(block_margin_m=0.05))


def _gap_problem() -> PlanningProblem:
    """A wall with a gap 0.35 m wider than the car: closed for R_coll = 0.2 m on each side,
    open for the last resort's 0.15 m."""
    gap = 1.5 + 2 * 0.175
    lo, hi = 10 - gap / 2, 10 + gap / 2
    walls = (np.array([[9, 0], [11, 0], [11, lo], [9, lo]]),
             np.array([[9, hi], [11, hi], [11, 20], [9, 20]]))
    return PlanningProblem(start=Pose(3, 10, 0), goal=Pose(16, 10, 0), bounds=(0, 0, 20, 20),
                           obstacles=walls)


def test_regression_thin_margin_retry_only_after_standing_two_seconds() -> None:
    """The last-resort margin is tried only once the ego has stood still degraded_after_s
    (thin detours at speed met collisions); then it finds the gap that R_coll closes."""
    warm_up()
    ladder = MarginLadder(PlannerParams().replace(time_limit_s=0.8), LadderParams())
    early = ladder.plan(_gap_problem(), standing_s=LadderParams().degraded_after_s - 0.1)
    assert not early.result.found  # no proof of NO_PATH here: the budget ran out (TIMEOUT)
    assert early.margin_m == 0.2 and not early.thin
    late = ladder.plan(_gap_problem(), standing_s=LadderParams().degraded_after_s)
    assert late.result.found and late.margin_m == 0.15 and late.thin
    # the path it found keeps 0.15 m (not 0.2 m) from the walls: check independently
    path = np.asarray(late.result.path)
    walls = np.array([[x, y] for x in np.linspace(9, 11, 21)
                      for y in (10 - 0.925, 10 + 0.925)])
    assert not points_in_swept_footprint(path, walls, 3.0, 1.5, 0.5, 0.149)
    # an optional plan (around traffic) never takes the last resort
    optional = ladder.plan(_gap_problem(), optional=True, standing_s=10.0)
    assert not optional.result.found and optional.margin_m == 0.2


def test_margin_ladder_plans_out_of_an_invalid_start() -> None:
    warm_up()
    near = (np.array([[2, 10.9], [8, 10.9], [8, 12], [2, 12]]),)  # 0.15 m left of the car
    prob = PlanningProblem(start=Pose(3, 10, 0), goal=Pose(16, 10, 0), bounds=(0, 0, 20, 20),
                           obstacles=near)
    out = MarginLadder(PlannerParams(), LadderParams()).plan(prob)
    assert out.result.found and out.margin_m == LadderParams().fallback_margin_m and out.thin


def test_direction_changes_counts_forward_reverse_switches() -> None:
    assert direction_changes(np.array([0.0, 1.0, 0.5, 0.01, -0.5, -1.0, 0.0, 1.0]), 0.05) == 2
    assert direction_changes(np.array([0.0, 1.0, 0.0, 1.0]), 0.05) == 0
    assert direction_changes(np.zeros(0), 0.05) == 0


def test_outcome_is_an_enum_with_the_interface_values() -> None:
    assert [o.value for o in Outcome] == ["reached_goal", "collision", "timeout", "stopped"]
    r = SimResult("s", "unstructured", 0, "stopped", None, 1.0, 1.0, math.inf, (), 0.0, 0.0, ())
    assert r.outcome is Outcome.STOPPED and not r.reached_goal
    assert r.to_dict()["outcome"] == "stopped" and r.to_dict()["min_clearance_m"] is None


def test_stopping_speed_stops_within_the_free_distance() -> None:
    p = DangerParams()  # 3 m/s^2 after 0.2 s, 0.5 m buffer
    assert stopping_speed(0.4, p) == 0.0
    v = 6.0
    free = p.stop_buffer_m + v * p.reaction_s + v * v / (2 * p.braking_mps2)
    assert stopping_speed(free, p) == pytest.approx(v)
    assert stopping_speed(math.inf, p) == math.inf


def _straight(n: int = 81) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0.0, 20.0, n)
    return np.column_stack([s, np.zeros(n), np.zeros(n)]), s


def test_first_contact_is_where_the_front_reaches_the_point() -> None:
    poses, s = _straight()
    g = VehicleGeometry()  # 3 m long, 0.5 m rear overhang: the front 2.5 m ahead
    assert first_contact_s(poses, s, np.array([[10.0, 0.3]]), g, 0.0) == pytest.approx(7.5)
    assert first_contact_s(poses, s, np.array([[10.0, 0.8]]), g, 0.0) == math.inf


def test_the_known_map_blocks_only_where_the_footprint_crosses_it() -> None:
    poses, _ = _straight(49)
    g = VehicleGeometry()
    lane_sides = sample_polylines([np.array([[0, -1.0], [30, -1.0]]),
                                   np.array([[0, 1.0], [30, 1.0]])], 0.1)
    d = assess(poses, np.zeros((0, 2)), (), g, DangerParams(), 0.3, lane_sides)
    assert not d.blocked and not d.crosses_map  # 0.25 m each side: a lane, not a crossing
    across = sample_polylines([np.array([[10.0, -1.0], [10.0, 1.0]])], 0.1)
    assert len(across) == 21
    d = assess(poses, np.zeros((0, 2)), (), g, DangerParams(), 0.3, across)
    assert d.crosses_map and d.blocked and d.hard and not d.by_traffic


def test_map_crossing_replans_and_without_a_plan_drives_up_to_it() -> None:
    cross = Danger(blocked=True, hard=True, crosses_map=True)
    state, action, _ = behave(BehaviourState(), obs(danger=cross), P)
    assert action.replan is ReplanReason.MAP
    state, _ = after_plan(state, obs(danger=cross), PlanOutcome(found=False), P)
    assert state.mode is Behaviour.SAFE_STOP and state.stop_cause == "map"
    # the free-distance limit (not a zero speed) brakes it before the crossing
    assert preferred_speed(state, 3.0, 2.0, P) == 2.0


def test_reverse_is_allowed_only_after_standing_without_a_plan() -> None:
    stop = BehaviourState(mode=Behaviour.SAFE_STOP, since_t=1.0, last_try_t=1.0,
                          still_since=1.0)
    _, action, _ = behave(stop, obs(t=1.0 + P.retry_period_s, danger=BLOCKED_HARD), P)
    assert action.replan is ReplanReason.BLOCKED and not action.reverse
    _, action, _ = behave(stop, obs(t=1.0 + max(P.reverse_after_s, P.retry_period_s) + 0.2,
                                    danger=BLOCKED_HARD), P)
    assert action.reverse
    moving = BehaviourState(still_since=None)
    _, action, _ = behave(moving, obs(danger=BLOCKED_HARD), P)
    assert not action.reverse


def test_a_reverse_manoeuvre_lasts_to_its_last_cusp() -> None:
    state, _, _ = behave(BehaviourState(), obs(danger=BLOCKED_HARD), P)
    state, changes = after_plan(state, obs(danger=BLOCKED_HARD),
                                PlanOutcome(found=True, s_m=0.0, manoeuvre_until_s=4.0), P)
    assert state.mode is Behaviour.MANOEUVRE
    assert changes[0].reason == "planned a reverse manoeuvre"
    state, _, _ = behave(state, obs(t=2.0, s=3.9), P)
    assert state.mode is Behaviour.MANOEUVRE
    state, _, _ = behave(state, obs(t=2.2, s=4.0), P)
    assert state.mode is Behaviour.FOLLOW


def test_standing_at_the_end_of_the_path_short_of_the_goal_plans_to_the_goal() -> None:
    end = Observation(t=5.0, s_m=10.0, lateral_error_m=0.0, speed_mps=0.0, danger=CLEAR,
                      tracks_settled=True, traffic_in_view=False, at_path_end=True)
    state = BehaviourState(still_since=4.9)
    state, action, _ = behave(state, end, P)
    # reverse at once: a forward search cannot turn round into the goal heading (it spent
    # 3536 expansions proving it before every reverse plan of the reverse-goal scene)
    assert action.replan is ReplanReason.GOAL and action.reverse
    state, _ = after_plan(state, end, PlanOutcome(found=False), P)
    assert state.mode is Behaviour.SAFE_STOP
    state, action, _ = behave(state, replace(end, t=5.2), P)
    assert state.mode is Behaviour.SAFE_STOP  # not "path ahead clear": it stands at the end


def test_last_guard_sees_contact_in_the_direction_of_motion() -> None:
    g = VehicleGeometry()
    wall = np.array([[3.0, y] for y in np.linspace(-1, 1, 21)])
    assert contact_ahead((0.0, 0.0, 0.0), 1, 0.6, wall, g)  # front at 2.5, wall at 3.0
    assert not contact_ahead((0.0, 0.0, 0.0), 1, 0.4, wall, g)
    assert not contact_ahead((0.0, 0.0, 0.0), -1, 5.0, wall, g)  # backing away


def test_creep_stops_at_once_when_a_return_enters_the_footprint() -> None:
    """Regression: creeping went on after a return moved inside the footprint itself (a
    static box seen from a new side) until the next plan, into a collision."""
    creep = BehaviourState(mode=Behaviour.CREEP, last_try_t=1.0)
    state, _, changes = behave(creep, obs(t=1.2, danger=BLOCKED_HARD), P)
    assert state.mode is Behaviour.SAFE_STOP and preferred_speed(state, 3.0, 2.0, P) == 0.0
    assert changes[0].reason == "blocked for real while creeping"


def test_standing_on_a_path_for_long_replans_as_stuck() -> None:
    state = BehaviourState(mode=Behaviour.MANOEUVRE, still_since=1.0, last_try_t=0.0,
                           manoeuvre_until_s=10.0)
    _, action, _ = behave(state, obs(t=1.0 + P.stuck_replan_s - 0.2), P)
    assert action.replan is None
    _, action, _ = behave(state, obs(t=1.0 + P.stuck_replan_s), P)
    assert action.replan is ReplanReason.STUCK


def test_facing_away_from_the_path_plans_a_reverse_manoeuvre_at_once() -> None:
    """The dead-end start: the ego faces a wall with its path behind it. It plans with reverse
    allowed at once (no standing first), and a failure stops it instead of 'path ahead clear'
    sending it forwards along a path it faces away from."""
    away = replace(obs(t=0.6), facing_away=True)
    state, action, _ = behave(BehaviourState(), away, P)
    assert action.replan is ReplanReason.HEADING and action.reverse
    state, _ = after_plan(state, away, PlanOutcome(found=False), P)
    assert state.mode is Behaviour.SAFE_STOP and preferred_speed(state, 0.0, 2.0, P) == 0.0
    # at the retry rate, still a reverse manoeuvre, and never "path ahead clear"
    state, action, changes = behave(state, replace(away, t=0.8), P)
    assert action.replan is None and state.mode is Behaviour.SAFE_STOP and changes == ()
    state, action, _ = behave(state, replace(away, t=0.6 + P.retry_period_s), P)
    assert action.replan is ReplanReason.HEADING and action.reverse
    state, _ = after_plan(state, away, PlanOutcome(found=True, manoeuvre_until_s=4.0), P)
    assert state.mode is Behaviour.MANOEUVRE


def test_regression_semistructured_replan_with_nothing_ahead_asks_the_planner() -> None:
    """A replan in a semistructured scene whose obstacle points all lie behind the ego (stuck
    in the middle of a manoeuvre, held by something behind it) returned no plan without
    calling the planner, every 3 s, until the time ran out. It now plans back onto the
    reference (here: to the goal, near the reference's end)."""
    import hybrid_planner as hp
    from hybrid_planner.sim.loop import ClosedLoop, _replan
    from hybrid_planner.vehicle import VehicleState

    from ._paths import ROOT

    scenario = hp.load_scenario(ROOT / "examples" / "fig11_semistructured.yaml")
    loop = ClosedLoop(scenario, 0)
    ego = VehicleState(12.0, 9.1, 0.1, 0.0)
    behind = np.array([[8.0 + 0.1 * k, 8.4] for k in range(10)])  # the obstacle, passed
    path = _replan(scenario, loop.p.prediction, ego, (), behind, loop.reference, True,
                   loop.goal, loop.run_planner, ReplanReason.STUCK)
    assert len(loop.plans) >= 1 and loop.plans[0].reason == "stuck"
    assert path is not None
    assert np.hypot(path[0, 0] - 12.0, path[0, 1] - 9.1) < 1e-6
    goal = scenario.ego.goal
    assert np.hypot(path[-1, 0] - goal.x, path[-1, 1] - goal.y) <= 0.5


# ------------------------------------------------------------------ a give-way run into
def test_regression_a_give_way_that_runs_into_a_vehicle_stops_and_is_planned_again() -> None:
    """semistructured-s1-0075: the forward leg of a give-way (planned 4 s before, against the
    traffic's next 2 s) turned back towards the oncoming car; the static block beyond the
    give-way's end hid the car (``by_traffic`` only when not blocked) and the manoeuvre drove
    on into it. Something in the way of the give-way piece itself: stop, then plan the
    give-way again from the standstill (reverse allowed), at the retry rate; what blocks only
    beyond the piece's end (the obstacle it gives way behind) is no reason."""
    lane = LaneView(leaves_lane=True, conflict=True)
    state = BehaviourState(mode=Behaviour.MANOEUVRE, manoeuvre_until_s=4.96,
                           give_way_until_s=4.98, give_way_t=5.4, last_try_t=5.4)

    def at(t: float, s: float, speed: float, hard_m: float = math.inf,
           traffic_m: float = math.inf) -> Observation:
        d = Danger(blocked=True, hard=True, hard_ahead_m=hard_m, traffic_ahead_m=traffic_m)
        return replace(obs(t=t, danger=d, s=s, traffic=True), speed_mps=speed, lane=lane)

    # the obstacle 3.9 m ahead, beyond the piece's end (4.98): drive on, no plan
    state, action, _ = behave(state, at(10.0, 3.1, 0.84, hard_m=3.9), P)
    assert action.replan is None and not state.braking_to_give_way
    assert state.mode is Behaviour.MANOEUVRE and preferred_speed(state, 3.1, 1.8, P) == 1.8
    # ... nor a vehicle beyond it
    _, action, _ = behave(state, at(10.0, 3.1, 0.84, hard_m=3.9, traffic_m=2.0), P)
    assert action.replan is None
    # the car's returns 1.19 m ahead, inside the piece: brake (no plan from a moving pose)
    state, action, _ = behave(state, at(10.2, 3.1, 0.84, hard_m=3.9, traffic_m=1.19), P)
    assert action.replan is None and state.braking_to_give_way
    assert preferred_speed(state, 3.1, 1.8, P) == 0.0
    # standing: the give-way again, with reverse
    state, action, _ = behave(state, at(10.6, 3.4, 0.0, hard_m=3.6, traffic_m=0.36), P)
    assert action.replan is ReplanReason.GIVE_WAY and action.reverse
    assert not state.braking_to_give_way
    done, changes = after_plan(state, at(10.6, 3.4, 0.0), PlanOutcome(
        found=True, s_m=0.0, manoeuvre_until_s=1.5, give_way_until_s=1.5), P)
    assert done.mode is Behaviour.MANOEUVRE and done.give_way_until_s == 1.5
    assert changes[-1].reason == "planned a reverse manoeuvre to give way"
    # not planned again within the retry period, if the new one is run into at once
    _, action, _ = behave(done, at(10.6 + P.retry_period_s - 0.2, 0.0, 0.0, traffic_m=0.3), P)
    assert action.replan is None
    _, action, _ = behave(done, at(10.6 + P.retry_period_s, 0.0, 0.0, traffic_m=0.3), P)
    assert action.replan is ReplanReason.GIVE_WAY
    # a static return inside the piece is run into as well
    _, action, _ = behave(done, at(12.0, 0.2, 0.0, hard_m=0.5), P)
    assert action.replan is ReplanReason.GIVE_WAY
    # not giving way (a plain manoeuvre): the same danger is the usual BLOCKED replan
    plain = replace(state, give_way_until_s=-math.inf)
    _, action, _ = behave(plain, replace(at(10.6, 3.4, 0.0, hard_m=3.6, traffic_m=0.36),
                                         lane=LaneView()), P)
    assert action.replan is ReplanReason.BLOCKED


def test_danger_says_how_far_ahead_the_hard_block_and_the_traffic_are() -> None:
    """``hard_ahead_m`` / ``traffic_ahead_m`` along the path from the ego's pose; a vehicle's
    returns are traffic whether or not a static return blocks too (``by_traffic`` stays the
    old "not blocked, but traffic")."""
    poses, s = _straight()  # along y = 0, a pose every 0.25 m
    g = VehicleGeometry()  # the front 2.5 m ahead of the rear axle
    car = Track(id=7, box=OrientedBox((6.5, 0.5), 3.0, 1.5, math.pi), velocity=(-0.9, 0.0),
                speed=0.9, is_moving=True, age_s=2.0, hits=20, time_since_update_s=0.0,
                points=np.zeros((0, 2)))
    side = np.array([[5.0, 0.5], [6.0, 0.5], [7.0, 0.5]])  # returns of the car's rear face
    wall = np.array([[12.0, 0.0], [12.0, 0.2]])  # static, farther on
    pts = np.concatenate([side, wall])
    now = 4  # the ego at s = 1.0
    d = assess(poses, pts, (car,), g, DangerParams(), 0.3, now=now, s_ahead=s)
    assert d.blocked and d.hard and not d.by_traffic
    # the wall: reached when the front (2.5 m ahead) is at x = 12 - hard margin
    assert d.hard_ahead_m == pytest.approx(12.0 - 2.5 - 1.0, abs=0.25)
    # the car: its nearest return 5.0, the front + block margin there
    assert d.traffic_ahead_m == pytest.approx(5.0 - 2.5 - 1.0, abs=0.25)
    # the car alone: by_traffic, no hard block
    d = assess(poses, side, (car,), g, DangerParams(), 0.3, now=now, s_ahead=s)
    assert d.by_traffic and not d.blocked and d.hard_ahead_m == math.inf
    assert d.traffic_ahead_m < math.inf
    # without the arc lengths: both unknown (inf), as before
    d = assess(poses, pts, (car,), g, DangerParams(), 0.3)
    assert d.hard_ahead_m == math.inf and d.traffic_ahead_m == math.inf


def test_regression_a_standing_vehicle_is_planned_round_as_a_whole_car() -> None:
    """unstructured-s429594-0017: a car that stopped with its body on the ego's goal, hidden
    behind a box, was re-tracked by the 2 m face the ego saw of it, 0.1 m thin: the goal looked
    free and the plan was a 21 m loop round to it. A track that once moved and stands is
    planned round by its full box (as much of a car as the sensor did not see free behind what
    it saw), unless that would lie over the ego itself; any other track by its box."""
    import types

    import hybrid_planner as hp
    from hybrid_planner.sim.loop import ClosedLoop, _replan
    from hybrid_planner.vehicle import VehicleState

    from ._paths import ROOT

    scenario = hp.load_scenario(ROOT / "examples" / "fig10_unstructured.yaml")
    loop = ClosedLoop(scenario, 0)
    seen: list[list[np.ndarray]] = []

    def run_planner(start, goal, obstacles, points, why):  # type: ignore[no-untyped-def]
        seen.append(obstacles)
        return types.SimpleNamespace(result=types.SimpleNamespace(found=False))

    face = OrientedBox((10.0, 14.0), 2.0, 0.1, 0.0)
    whole = OrientedBox((10.0, 14.8), 4.0, 1.7, 0.0)
    car = Track(id=27, box=face, velocity=(0.0, 0.0), speed=0.0, is_moving=False, age_s=5.0,
                hits=50, time_since_update_s=0.0, points=np.zeros((0, 2)), full_box=whole)
    far = VehicleState(2.0, 2.0, 0.0, 0.0)

    def obstacles(ego: VehicleState, vehicles: frozenset[int]) -> np.ndarray:
        seen.clear()
        _replan(scenario, loop.p.prediction, ego, (car,), np.zeros((0, 2)), loop.reference,
                False, loop.goal, run_planner, ReplanReason.BLOCKED, None, vehicles)
        (only,) = seen[0]
        return np.asarray(only)

    assert np.allclose(obstacles(far, frozenset({27})), whole.corners())
    assert np.allclose(obstacles(far, frozenset()), face.corners())  # never moved: its box
    # the full box over the ego's own footprint: the box
    beside = VehicleState(9.0, 15.2, 0.0, 0.0)
    assert np.allclose(obstacles(beside, frozenset({27})), face.corners())
