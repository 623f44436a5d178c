"""The ego's behaviour layer: what it does next, as pure functions of values.

The closed loop (``sim/loop.py``) measures; this module decides. Its state is one frozen
:class:`BehaviourState`; every planning period the loop builds one frozen
:class:`Observation` (where the ego is on its path, how fast it goes, the danger assessment of
the path ahead, whether the tracks nearby are settled, whether traffic is in view) and calls
:func:`behave`, which returns the next state and an :class:`Action`: whether to plan and why
(a :class:`ReplanReason`). After a plan the loop reports its :class:`PlanOutcome` to
:func:`after_plan`; after each control step it reports standing and holding to
:func:`after_control`; the speed wanted along the path is :func:`preferred_speed`. Every change of
:class:`Behaviour` is returned as a :class:`Transition` (time, from, to, why) that the result
records. Nothing here simulates, plans or reads files; the unit tests drive these functions
with synthetic observations.

The behaviours:

- ``FOLLOW``: following the reference or a plan at the desired speed.
- ``MANOEUVRE``: driving a plan that was cleared only with a thin margin (slowly, through its
  tight first metres); back to ``FOLLOW`` once past them.
- ``CREEP``: the path ahead is free but tighter than the danger margin and no better plan was
  found: along it at the creep speed, re-planning at a low rate.
- ``YIELD``: the path ahead is blocked by a moving vehicle; the velocity planner holds back;
  after ``yield_before_replan_s`` a way round is sought.
- ``WAIT_FOR_GAP``: no plan exists now while traffic is in view (or something stands on the
  goal itself): stand and re-plan at a low rate; waiting for traffic is never failure (the
  drive ends ``timeout`` if time runs out).
- ``SAFE_STOP``: no plan exists and nothing that moves is in view: brake, re-plan at a low
  rate; after ``stopped_after_s`` standing here the drive ends ``stopped`` (``stop_reason``).
- ``ARRIVED``: at the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum


class Behaviour(StrEnum):
    FOLLOW = "follow"
    MANOEUVRE = "manoeuvre"
    CREEP = "creep"
    YIELD = "yield"
    WAIT_FOR_GAP = "wait_for_gap"
    SAFE_STOP = "safe_stop"
    ARRIVED = "arrived"


class ReplanReason(StrEnum):
    """Why a plan was asked for (``plans[].reason`` of a run)."""

    BLOCKED = "blocked"  # a static return inside the swept footprint (+ margin) ahead
    MAP = "map"  # the path ahead crosses a known road boundary or the scenario bounds
    TRAFFIC = "traffic"  # a moving vehicle has blocked the path for yield_before_replan_s
    DEVIATION = "deviation"  # the lateral error exceeds deviation_replan_m
    RETRY = "retry"  # the last plan failed: try again at the retry rate
    STUCK = "stuck"  # held before an object for stuck_replan_s although no check found it
    GOAL = "goal"  # standing at the end of the path, but not at the goal (its heading)
    GIVE_WAY = "give_way"  # in the other lane, an oncoming vehicle meets the ego: back out
    HEADING = "heading"  # the ego faces against the path it should follow (a dead-end start)


class StopReason(StrEnum):
    """Why a drive ended ``stopped``."""

    NO_PATH = "no_path"  # blocked by static objects and the planner found no way
    MAP = "map"  # the path crosses the known map (road boundary, bounds) and no plan avoids it


@dataclass(frozen=True)
class BehaviourParams:
    """How the ego behaves (defaults: docs/closed_loop.md)."""

    creep_speed_mps: float = 0.5  # along a path blocked only within the danger margin
    thin_slow_m: float = 5.0  # ... and along the first metres of a path planned thinly
    deviation_replan_m: float = 1.0  # lateral error that forces a replan
    retry_period_s: float = 0.5  # a failed plan is retried at this period (2 Hz)
    yield_before_replan_s: float = 2.5  # blocked only by traffic: wait this long, then replan
    stuck_replan_s: float = 3.0  # held before an object this long: plan again
    track_settle_s: float = 0.6  # a plan waits until new tracks nearby are this old
    stopped_after_s: float = 10.0  # standing in SAFE_STOP this long: the drive is stopped
    reverse_after_s: float = 1.0  # standing without a plan this long: plans may reverse
    wait_after_s: float = 3.0  # standing without a plan this long: ...
    wait_retry_period_s: float = 1.0  # ... re-plan at this lower rate
    occlusion_wait_s: float = 3.0  # the other lane hidden at its entry this long: edge out
    give_way_speed_mps: float = 0.1  # a give-way is planned once the ego is this slow
    give_way_hold_s: float = 10.0  # back in the own lane, wait at most this long for traffic
    stalled_give_way_s: float = 2.0  # standing before the other lane this long, the vehicle
    # it waits for standing too (each waiting for the other): give way, back along the lane
    goal_occupant_range_m: float = 1.5  # off a road, what stands on the goal this close to the
    # ego (footprint to box) may be waiting for it to make room (Observation.goal_occupant_close)

    def __post_init__(self) -> None:
        for name in ("creep_speed_mps", "deviation_replan_m", "retry_period_s",
                     "stopped_after_s", "wait_retry_period_s", "give_way_speed_mps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("thin_slow_m", "yield_before_replan_s", "stuck_replan_s",
                     "track_settle_s", "reverse_after_s", "wait_after_s",
                     "occlusion_wait_s", "give_way_hold_s", "stalled_give_way_s",
                     "goal_occupant_range_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Danger:
    """The danger assessment of the path ahead (``sim/danger.py``).

    ``blocked``: a static return inside the swept footprint grown by the block margin;
    ``hard``: ... inside the footprint grown only by the hard margin (blocked for real);
    ``by_traffic``: not blocked, but a moving track's return inside the grown footprint;
    ``crosses_map``: the path crosses the known map (blocked and hard too);
    ``hard_ahead_m``: arc length from the ego to the first pose ahead whose footprint, grown by
    the hard margin, holds a static return or crosses the map (``inf``: none);
    ``traffic_ahead_m``: ... whose footprint, grown by the block margin, holds a moving
    track's return, whether or not static returns block too (``inf``: none)."""

    blocked: bool = False
    hard: bool = False
    by_traffic: bool = False
    crosses_map: bool = False  # the footprint crosses a known road boundary or the bounds
    hard_ahead_m: float = math.inf
    traffic_ahead_m: float = math.inf


@dataclass(frozen=True)
class LaneView:
    """The other lane along the path ahead (``sim/lane.py``; semistructured scenes only).

    ``leaves_lane``: the path ahead (or the ego now) leaves the own lane; ``in_other_lane``:
    the ego's footprint is out of it now; ``entry_ahead_m`` / ``exit_ahead_m``: arc length
    ahead to where the footprint leaves it and is back in it; ``conflict``: a tracked vehicle,
    predicted at constant velocity, meets the ego on that stretch before it is back;
    ``visible``: the stretch (and a look-out beyond) is not occluded within sensor range;
    ``traffic_ahead``: a vehicle (moving, or standing after it once moved) ahead on the road
    has not passed the ego yet (computed whether or not the path leaves the lane);
    ``conflict_standing``: every vehicle in conflict stands (it once moved: it waits too);
    ``standing_close``: a vehicle that once moved stands within the conflict clearance of
    the ego's footprint where it is now (computed whether or not the path leaves the lane)."""

    leaves_lane: bool = False
    in_other_lane: bool = False
    entry_ahead_m: float = math.inf
    exit_ahead_m: float = math.inf
    conflict: bool = False
    visible: bool = True
    traffic_ahead: bool = False  # a vehicle track ahead on the road has not passed the ego
    conflict_standing: bool = False  # the vehicles in conflict stand (waiting for the ego?)
    standing_close: bool = False  # a vehicle that once moved stands close to the ego now


@dataclass(frozen=True)
class Observation:
    """What the behaviour layer knows at one planning period."""

    t: float
    s_m: float  # arc length of the ego on the path it follows
    lateral_error_m: float
    speed_mps: float
    danger: Danger
    tracks_settled: bool  # every track within the look-ahead is track_settle_s old
    traffic_in_view: bool  # a moving track is in view
    at_path_end: bool = False  # standing at the end of the path followed, not at the goal
    lane: LaneView = LaneView()  # the other lane along the path (semistructured)
    facing_away: bool = False  # the ego faces more than 90 deg away from its forward path
    junction_hold: bool = False  # held before a junction's stop line (sim/junction.py)
    # off a road (no lane): a vehicle that once moved stands close to the ego where it stands
    # (sim/lane.py ``standing_close``): waiting for the ego, as the ego may wait for it
    vehicle_standing_close: bool = False
    # off a road: something standing on the goal stands within goal_occupant_range_m of the
    # ego (a vehicle tracked anew, too slow to count as moving, looks like any object)
    goal_occupant_close: bool = False


@dataclass(frozen=True)
class PlanOutcome:
    """What a plan asked for by :func:`behave` gave."""

    found: bool
    thin: bool = False  # found only with a margin thinner than R_coll
    s_m: float = 0.0  # where the ego is on the new path (when found)
    refused: bool = False  # found, but the loop did not take it (a long way round traffic)
    manoeuvre_until_s: float = 0.0  # arc length of the last cusp on the new path (0: none)
    give_way_until_s: float = 0.0  # a give-way plan: arc length where it is back in its lane
    goal_occupied: bool = False  # not found: the drive's goal pose itself collides


@dataclass(frozen=True)
class Transition:
    t: float
    from_: Behaviour
    to: Behaviour
    reason: str

    def to_dict(self) -> dict[str, object]:
        return {"t": round(self.t, 6), "from": self.from_.value, "to": self.to.value,
                "reason": self.reason}


@dataclass(frozen=True)
class BehaviourState:
    mode: Behaviour = Behaviour.FOLLOW
    since_t: float = 0.0  # when mode was entered
    traffic_block_since: float | None = None
    held_since: float | None = None  # standing, held by the velocity planner for an object
    still_since: float | None = None  # standing, for whatever reason
    last_try_t: float = -math.inf
    thin_until_s: float = -math.inf  # a thin plan is driven slowly up to this arc length
    manoeuvre_until_s: float = -math.inf  # a reverse manoeuvre lasts up to its last cusp
    pending: ReplanReason | None = None  # the reason of the plan being made
    stop_cause: StopReason = StopReason.NO_PATH  # why the last plan that failed was needed
    # the lane-entry gate: waiting (WAIT_FOR_GAP with the path kept) before the arc length
    # gate_s where the path enters the other lane, since gate_since
    gate_s: float = math.inf
    gate_since: float | None = None
    gave_way: bool = False  # the gate is the end of a give-way: wait for the traffic to pass
    edging: bool = False  # entering an occluded other lane at the creep speed until in view
    give_way_until_s: float = -math.inf  # giving way (back into the own lane) up to here
    give_way_t: float = -math.inf  # when that give-way was planned
    braking_to_give_way: bool = False  # met in the other lane while moving: stop, then plan
    goal_wait: bool = False  # the last plan found the goal occupied (waiting for it)

    @property
    def no_path(self) -> bool:
        """Standing for want of a plan (not at a lane-entry gate, which keeps its path)."""
        return self.mode in (Behaviour.SAFE_STOP, Behaviour.WAIT_FOR_GAP) \
            and self.gate_s == math.inf


@dataclass(frozen=True)
class Action:
    """What the loop does this period: plan (``replan`` not None) or follow what it follows."""

    replan: ReplanReason | None = None
    reverse: bool = False  # the plan may drive backwards (a reverse manoeuvre)


def _to(state: BehaviourState, mode: Behaviour, t: float, reason: str,
        out: list[Transition]) -> BehaviourState:
    if mode is state.mode:
        return state
    out.append(Transition(t, state.mode, mode, reason))
    return replace(state, mode=mode, since_t=t)


def behave(state: BehaviourState, obs: Observation, p: BehaviourParams
           ) -> tuple[BehaviourState, Action, tuple[Transition, ...]]:
    """One planning period: the next state, the action, and the behaviour changes made."""
    out: list[Transition] = []
    t, d = obs.t, obs.danger
    if d.by_traffic:
        since = state.traffic_block_since if state.traffic_block_since is not None else t
        state = replace(state, traffic_block_since=since)
        if state.mode in (Behaviour.FOLLOW, Behaviour.MANOEUVRE, Behaviour.CREEP):
            state = _to(state, Behaviour.YIELD, t, "traffic on the path", out)
    else:
        state = replace(state, traffic_block_since=None)
        if state.mode is Behaviour.YIELD:
            state = _to(state, Behaviour.FOLLOW, t, "traffic cleared", out)
    if state.mode is Behaviour.CREEP and d.hard:
        # creeping is only for a path free of returns itself: one inside the footprint now
        state = _to(state, Behaviour.SAFE_STOP, t, "blocked for real while creeping", out)
    if state.mode is Behaviour.MANOEUVRE and obs.s_m >= max(state.thin_until_s,
                                                            state.manoeuvre_until_s):
        state = _to(state, Behaviour.FOLLOW, t, "manoeuvre done", out)

    state = _give_way_hold(state, obs, p, out)
    state = _lane_gate(state, obs, p, out)
    lane = obs.lane
    giving_way = obs.s_m < state.give_way_until_s
    meets = lane.in_other_lane and lane.conflict and not giving_way
    # Giving way, the give-way piece itself runs into something before its end: a vehicle
    # that its plan, which keeps out of the traffic's next give_way_horizon_s only, did not
    # foresee there (semistructured-s1-0075: a forward leg that turned back towards the
    # oncoming car, 4 s after the plan), or a return that blocks for real. Stop, then plan the
    # give-way again from where the ego stands (whatever blocks beyond the piece's end, the
    # obstacle it gives way behind, is the wait at its end, not this).
    way_blocked = giving_way and (min(d.hard_ahead_m, d.traffic_ahead_m)
                                  < state.give_way_until_s - obs.s_m)
    # Standing before the other lane, the vehicle it waits for standing too: each waits for
    # the other (the ego's nose near the other lane leaves the vehicle too little room to
    # pass, as B-ORCA judges it). The ego gives way: back along its lane, out of the way.
    # (Or, without a path into the other lane, e.g. after a plan failed, a vehicle that once
    # moved stands right beside the ego: semistructured-s147535-0031.)
    # Off a road, waiting without a plan (the goal occupied, no way round) beside a vehicle
    # that once moved and stands too: the same, each waiting for the other (B-ORCA holds a
    # car that the standing ego blocks: unstructured-s20261224-0049 stood 25 s so, the car on
    # the ego's goal): the ego gives way, back along the way it came. So too when it waits
    # for its goal and what stands on it stands close to the ego: a car tracked anew there,
    # too slow to count as moving, looks like any object (unstructured-s429594-0076).
    stalled = (not lane.in_other_lane and not giving_way and not state.gave_way
               and standing_for(state, t) >= p.stalled_give_way_s
               and ((lane.leaves_lane and lane.conflict and lane.conflict_standing)
                    or lane.standing_close
                    or (state.no_path and (obs.vehicle_standing_close
                                           or (state.goal_wait and obs.goal_occupant_close)))))
    # A give-way is planned from where the ego stands: a path that starts at a moving pose is
    # overshot while braking for its first cusp (steered for reverse while still rolling on)
    moving = abs(obs.speed_mps) > p.give_way_speed_mps
    braking = (meets or way_blocked) and moving
    if state.braking_to_give_way != braking:
        state = replace(state, braking_to_give_way=braking)
    # giving way, and waiting after it: the path beyond the give-way (the own lane, into the
    # obstacle passed) is not planned round until the traffic has passed
    quiet = giving_way or state.gave_way

    reason: ReplanReason | None = None
    waited = t - state.last_try_t
    # while standing without a plan for long, re-plan at the lower waiting rate
    retry = (p.wait_retry_period_s if state.no_path
             and standing_for(state, t) >= p.wait_after_s else p.retry_period_s)
    if obs.facing_away:
        # a forward path the ego faces away from cannot be followed forwards (it would drive
        # into whatever it faces: a dead end): a manoeuvre with reverse onto it, at once
        reason = ReplanReason.HEADING
    elif d.crosses_map:
        reason = ReplanReason.MAP
    elif meets:
        # met in the other lane: back into the own lane, once standing
        reason = None if moving else ReplanReason.GIVE_WAY
    elif way_blocked:
        # (at the retry rate: a give-way planned anew may run into the same at once)
        reason = None if moving or waited < p.retry_period_s else ReplanReason.GIVE_WAY
    elif stalled:
        reason = ReplanReason.GIVE_WAY
    elif d.blocked:
        reason = ReplanReason.BLOCKED
    elif (d.by_traffic and state.traffic_block_since is not None
          and t - state.traffic_block_since >= p.yield_before_replan_s):
        reason = ReplanReason.TRAFFIC  # yielded long enough: look for a way round
    elif abs(obs.lateral_error_m) > p.deviation_replan_m:
        reason = ReplanReason.DEVIATION
    elif state.no_path and waited >= retry:
        reason = ReplanReason.RETRY
    elif (state.held_since is not None and t - state.held_since >= p.stuck_replan_s
          and waited >= p.stuck_replan_s and state.gate_s == math.inf
          and not obs.junction_hold):
        reason = ReplanReason.STUCK  # standing before an object the checks let through
    elif (state.mode in (Behaviour.FOLLOW, Behaviour.MANOEUVRE, Behaviour.CREEP)
          and not obs.at_path_end and standing_for(state, t) >= p.stuck_replan_s
          and waited >= p.stuck_replan_s and not obs.junction_hold):
        reason = ReplanReason.STUCK  # standing on a path for whatever reason (a cusp not
        # reached, a guard that holds): plan again from where it stands
    elif obs.at_path_end and waited >= retry:
        reason = ReplanReason.GOAL  # the path ended short of the goal pose: plan to it
    if quiet and reason in (ReplanReason.BLOCKED, ReplanReason.MAP, ReplanReason.TRAFFIC,
                            ReplanReason.GOAL):
        reason = None
    if reason is not None and (state.no_path or state.mode is Behaviour.CREEP) \
            and waited < retry:
        reason = None  # a failed plan is retried at the retry rate, not every period
    if reason is not None and not obs.tracks_settled:
        reason = None  # moving or not? a plan around a new track waits a scan or two
    if reason is None:
        if not d.blocked and not obs.at_path_end and not meets and not obs.facing_away \
                and state.gate_s == math.inf \
                and state.mode in (Behaviour.CREEP, Behaviour.SAFE_STOP, Behaviour.WAIT_FOR_GAP):
            state = _to(state, Behaviour.FOLLOW, t, "path ahead clear", out)
        return state, Action(), tuple(out)
    state = replace(state, last_try_t=t, pending=reason)
    # Reverse manoeuvres once standing without a plan (forward search failed) for a while:
    # backing up out of a dead end, into the goal heading, or out of the oncoming lane.
    # A goal heading the path did not give, or a path the ego faces away from: a manoeuvre
    # with reverse at once (a forward-only search would only prove, at full cost, that the
    # car cannot turn round forwards; with reverse the search still prefers forward driving).
    # Stuck (standing stuck_replan_s on a path that something holds): reverse too, the way
    # out of a stop close against what it faces (a bound the last guard stopped it at).
    reverse = ((state.no_path and standing_for(state, t) >= p.reverse_after_s)
               or reason in (ReplanReason.GIVE_WAY, ReplanReason.GOAL, ReplanReason.HEADING,
                             ReplanReason.STUCK))
    return state, Action(replan=reason, reverse=reverse), tuple(out)


def _give_way_hold(state: BehaviourState, obs: Observation, p: BehaviourParams,
                   out: list[Transition]) -> BehaviourState:
    """At the end of a give-way (back in the own lane), wait until the traffic ahead has
    passed (at most ``give_way_hold_s``); then go on along the path (and plan round the
    obstacle again)."""
    t = obs.t
    if state.gave_way:
        waited = t - state.gate_since if state.gate_since is not None else 0.0
        if obs.lane.traffic_ahead and waited < p.give_way_hold_s:
            return state
        state = replace(state, gate_s=math.inf, gate_since=None, gave_way=False)
        why = "oncoming traffic passed" if not obs.lane.traffic_ahead else "waited long enough"
        return _to(state, Behaviour.FOLLOW, t, why, out)
    end = state.give_way_until_s
    # done: at the end of the give-way piece, or standing on it (the tracker stops at a cusp
    # a little off its arc length) since it was planned (standing before, while it waited
    # for the traffic, is no sign that it is done)
    stood = (t - max(state.still_since, state.give_way_t)
             if state.still_since is not None else 0.0)
    if end == -math.inf or (obs.s_m < end - 0.3 and stood < p.reverse_after_s):
        return state
    if obs.lane.in_other_lane:
        # not out of the other lane after all (tracking error at the end of a manoeuvre):
        # give way again from here
        return replace(state, give_way_until_s=-math.inf)
    state = replace(state, give_way_until_s=-math.inf, gate_s=end, gate_since=t, gave_way=True)
    return _to(state, Behaviour.WAIT_FOR_GAP, t, "gave way: waiting for the traffic to pass",
               out)


def _lane_gate(state: BehaviourState, obs: Observation, p: BehaviourParams,
               out: list[Transition]) -> BehaviourState:
    """The lane-entry gate (paper Fig. 11): before the path enters the other lane, wait for a
    gap when a tracked vehicle would meet the ego there, or while the stretch is hidden (for
    at most ``occlusion_wait_s``, then edge out at the creep speed until it is in view)."""
    t, lane = obs.t, obs.lane
    if state.gave_way:
        return state
    held = state.gate_s < math.inf
    if state.edging and (lane.visible or not lane.leaves_lane):
        state = replace(state, edging=False)
    if held and (not lane.leaves_lane or lane.in_other_lane):
        # the path no longer enters the other lane ahead, or the ego is in it already
        state = replace(state, gate_s=math.inf, gate_since=None)
        return _to(state, Behaviour.FOLLOW, t, "lane-entry gate left", out)
    if not lane.leaves_lane or lane.in_other_lane or obs.s_m < state.give_way_until_s:
        return state
    if not held and state.mode not in (Behaviour.FOLLOW, Behaviour.MANOEUVRE,
                                       Behaviour.YIELD, Behaviour.CREEP):
        return state
    waited = t - state.gate_since if state.gate_since is not None else 0.0
    hidden = not lane.visible and not state.edging and waited < p.occlusion_wait_s
    if lane.conflict or hidden:
        if held:
            return state
        state = replace(state, gate_s=obs.s_m + lane.entry_ahead_m, gate_since=t)
        why = ("oncoming vehicle: waiting for a gap" if lane.conflict
               else "other lane not in view")
        return _to(state, Behaviour.WAIT_FOR_GAP, t, why, out)
    if not held:
        return state
    edging = not lane.visible
    state = replace(state, gate_s=math.inf, gate_since=None, edging=edging)
    why = "other lane still hidden: edging out" if edging else "gap in the other lane"
    return _to(state, Behaviour.FOLLOW, t, why, out)


def after_plan(state: BehaviourState, obs: Observation, outcome: PlanOutcome,
               p: BehaviourParams) -> tuple[BehaviourState, tuple[Transition, ...]]:
    """The state once the plan asked for by :func:`behave` has given ``outcome``."""
    out: list[Transition] = []
    t, reason = obs.t, state.pending
    state = replace(state, pending=None)
    if reason is ReplanReason.TRAFFIC:
        state = replace(state, traffic_block_since=t)  # yield again before the next attempt
    if outcome.found and not outcome.refused:
        gave_way = reason is ReplanReason.GIVE_WAY
        state = replace(state, manoeuvre_until_s=outcome.manoeuvre_until_s
                        if outcome.manoeuvre_until_s > 0 else -math.inf,
                        gate_s=math.inf, gate_since=None, edging=False, gave_way=False,
                        goal_wait=False,
                        give_way_until_s=outcome.give_way_until_s if gave_way else -math.inf,
                        give_way_t=t if gave_way else -math.inf)
        if gave_way and state.mode is Behaviour.MANOEUVRE:
            # (a manoeuvre already: the transition below would not be recorded)
            state = _to(state, Behaviour.FOLLOW, t, "giving way", out)
        if outcome.manoeuvre_until_s > 0:
            state = replace(state, thin_until_s=outcome.s_m + p.thin_slow_m
                            if outcome.thin else -math.inf)
            why = "planned a reverse manoeuvre" + (" to give way" if gave_way else "")
            state = _to(state, Behaviour.MANOEUVRE, t, why, out)
        elif gave_way:
            state = replace(state, thin_until_s=-math.inf)
            state = _to(state, Behaviour.FOLLOW, t, "giving way: out of the traffic's way", out)
        elif outcome.thin:
            state = replace(state, thin_until_s=outcome.s_m + p.thin_slow_m)
            state = _to(state, Behaviour.MANOEUVRE, t, "planned with a thin margin", out)
        else:
            state = replace(state, thin_until_s=-math.inf)
            mode = Behaviour.YIELD if state.mode is Behaviour.YIELD else Behaviour.FOLLOW
            state = _to(state, mode, t, f"planned ({reason})", out)
        return state, tuple(out)
    if reason is ReplanReason.TRAFFIC:
        # no (short) way round the traffic: keep yielding, and a wait at the lane-entry gate
        # goes on (the gate's path is still free; ending the wait here sent the ego from
        # WAIT_FOR_GAP to FOLLOW and straight back, every few seconds)
        return state, tuple(out)
    # A plan that failed ends a wait at the lane-entry gate (its path is blocked now): from
    # here on the ego waits without a plan, re-planning at the retry rate.
    state = replace(state, gate_s=math.inf, gate_since=None, gave_way=False,
                    goal_wait=outcome.goal_occupied)
    if outcome.goal_occupied and reason is not ReplanReason.TRAFFIC:
        # Something stands on the goal itself: no search proved that no way exists (a
        # vehicle that stopped there, tracked anew and too slow to count as moving, looked
        # static: unstructured-s429594-0017 ended stopped 1 m short). Wait for the goal to
        # clear, re-planning at the waiting rate; a goal that never clears ends in timeout.
        return _to(state, Behaviour.WAIT_FOR_GAP, t, "goal occupied: waiting", out), tuple(out)
    if reason is ReplanReason.BLOCKED and not obs.danger.hard:
        # blocked only within the margin: the path is still free, just tighter than wanted
        return _to(state, Behaviour.CREEP, t, "no plan; path free within the margin",
                   out), tuple(out)
    if reason in (ReplanReason.BLOCKED, ReplanReason.MAP, ReplanReason.RETRY,
                  ReplanReason.DEVIATION, ReplanReason.GOAL, ReplanReason.GIVE_WAY,
                  ReplanReason.HEADING):
        if reason is not ReplanReason.RETRY:
            cause = StopReason.MAP if reason is ReplanReason.MAP else StopReason.NO_PATH
            state = replace(state, stop_cause=cause)
        mode = Behaviour.WAIT_FOR_GAP if obs.traffic_in_view else Behaviour.SAFE_STOP
        why = "no plan; traffic in view" if obs.traffic_in_view else "no plan"
        return _to(state, mode, t, why, out), tuple(out)
    return state, tuple(out)


def after_control(state: BehaviourState, t: float, standing: bool, held_by_object: bool
                  ) -> BehaviourState:
    """Standing and holding times, once the control step has been computed."""
    still = (state.still_since if state.still_since is not None else t) if standing else None
    held = ((state.held_since if state.held_since is not None else t)
            if standing and held_by_object else None)
    if still == state.still_since and held == state.held_since:
        return state
    return replace(state, still_since=still, held_since=held)


def preferred_speed(state: BehaviourState, s_m: float, desired_mps: float,
                    p: BehaviourParams, gate_speed_mps: float = math.inf) -> float:
    """The speed the ego wants along its path (the velocity planner may lower it).
    ``gate_speed_mps``: the speed from which it stops before ``state.gate_s`` (the loop's
    braking model), used while it waits at a lane-entry gate."""
    if state.braking_to_give_way:
        return 0.0  # stop first, then plan the give-way from there
    if state.gate_s < math.inf:
        return min(desired_mps, gate_speed_mps)  # up to the other lane, not into it
    if state.no_path:
        # A known map crossing without a way round is driven up to: the free-distance speed
        # limit (sim/danger.py) brakes the ego before the crossing. Anything else: stop.
        if state.mode is Behaviour.SAFE_STOP and state.stop_cause is StopReason.MAP:
            return desired_mps
        return 0.0
    if state.mode is Behaviour.CREEP or s_m < state.thin_until_s or state.edging:
        return min(desired_mps, p.creep_speed_mps)
    return desired_mps


def standing_for(state: BehaviourState, t: float) -> float:
    """How long the ego has stood still (0 when moving)."""
    return 0.0 if state.still_since is None else t - state.still_since


def is_stopped(state: BehaviourState, t: float, standing_since: float | None,
               p: BehaviourParams) -> bool:
    """Whether the drive ends ``stopped``: standing (since ``standing_since``) in SAFE_STOP,
    both for stopped_after_s. WAIT_FOR_GAP never ends a drive: waiting for traffic is not
    failure."""
    return (state.mode is Behaviour.SAFE_STOP and standing_since is not None
            and t - max(standing_since, state.since_t) >= p.stopped_after_s)
