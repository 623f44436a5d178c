"""Right of way for the B-ORCA traffic: which preferred velocity each vehicle hands to ORCA.

ORCA alone is local. Vehicles that swap sides through one open area slow down symmetrically,
turn their noses into each other's sides and stand there: a car cannot move sideways or (our
traffic) backwards, so once it faces another car closely, waiting is all that is left.
Drivers avoid that before it happens. This module applies their rules to the *preferred*
velocity, before the linear program:

* **keep right** (the passing side): a vehicle with an oncoming body ahead of it, not yet
  clearly on its left, turns its preferred direction ``keep_right_deg`` to the right. Both
  vehicles of an oncoming pair do it, so they pass left side to left side.
* **give way** (priority, a deterministic symmetry breaker): the vehicles are ranked by id.
  A vehicle waits (preferred velocity 0) when its preferred motion would come into contact
  within ``horizon_s`` with a higher-ranked vehicle (and, with ``give_way_to_ego``, a body
  that does not take part), both predicted at their current velocities, and waiting lets
  all of those pass: standing still, it is not reached within ``wait_horizon_s``. If
  waiting does not help (the other one comes straight at it), the vehicle does not wait;
  ORCA and keep right do the rest. Lower-ranked vehicles give way to it.

Contact is judged with the discs that cover the footprints (the ORCA discs with their
margins, plus ``clearance_m``), translating with the two velocities.

The model adds two helpers to the path's preferred velocity (``agents``): a preferred
direction more than ``max_turn_deg`` off the heading is turned to that angle (a car can only
turn towards a point behind it, the closest allowed velocity to it would be standing still),
standing vehicles (slower than ``standing_speed_mps``) are obstacles of the detour, like
static ones, within ``standing_lookahead_m``, and a vehicle blocked for ``escape_after_s``
backs up for ``escape_time_s`` (reverse gear of the allowed set) to get out of a deadlock.

Only the preferred velocity changes: the ORCA half-planes, the allowed velocities and the
static half-planes that give the collision-avoidance guarantee are the same as without this
layer, so the guarantee is unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray
from . import _kernels


@dataclass(frozen=True, slots=True)
class YieldParams:
    """Parameters of the right-of-way layer. Angles in degrees, times in s, distances in m."""

    enabled: bool = True
    """Off: every vehicle hands its path's preferred velocity to ORCA unchanged (B-ORCA as
    it was, which can stand in a deadlock)."""
    horizon_s: float = 4.0
    """How far ahead the straight-line predictions look for a conflict (and, times the two
    speeds, how far ahead an oncoming body makes a vehicle keep right)."""
    wait_horizon_s: float = 10.0
    """Waiting is a way out of a conflict only if the other one does not reach the waiting
    vehicle within this time (waiting must not merely postpone the meeting)."""
    clearance_m: float = 0.2
    """Added to the two disc radii for a conflict: below the 0.26 m between the discs of two
    cars side by side in neighbouring 2 m lanes, so lane traffic does not wait."""
    keep_right_deg: float = 20.0
    """Turn of the preferred direction to the right when an oncoming body is ahead."""
    pass_clearance_m: float = 1.0
    """An oncoming body is no longer a reason to keep right once it is this far beyond the
    two half-widths to the side."""
    max_turn_deg: float = 60.0
    """A preferred velocity further off the vehicle's heading is turned to this angle."""
    standing_speed_mps: float = 0.2
    """Bodies slower than this stand: nobody waits for them, they are driven round."""
    standing_lookahead_m: float = 4.5
    """Length of the corridor ahead (beyond the half-length) that must be free of standing
    bodies; a blocked one turns the preferred direction like a static obstacle does."""
    standing_max_turn_deg: float = 40.0
    """Largest detour turn for standing bodies alone (a wider one only for static
    obstacles): beyond it the vehicle keeps its direction and ORCA stops it behind them."""
    give_way_to_ego: bool = False
    """Give way to the passive bodies (the ego) as to higher-ranked vehicles. Off by default:
    the ego's own planner gives way to traffic, and two that each wait for the other would
    stand together (ORCA with full responsibility keeps the traffic clear of the ego)."""
    goal_occupied_m: float = 3.0
    """A standing body whose footprint centre is this close to a vehicle's path end is not
    driven round by that vehicle (it waits in front of it until it leaves)."""
    blocked_pref_mps: float = 0.3
    """A vehicle whose preferred speed is above this wants to go ..."""
    blocked_speed_mps: float = 0.15
    """... and is blocked when it and its ORCA velocity are slower than this: standing, or
    crawling with its nose close to another body (ORCA lets it close the gap only at the
    gap's rate, so it never gets through, and backing up is the way out)."""
    escape_after_s: float = 2.0
    """Blocked this long, a vehicle backs up (if its limits let it reverse)."""
    escape_time_s: float = 1.5
    """How long it backs up, straight back ..."""
    escape_speed_mps: float = 0.5
    """... at most this fast (and within its reverse limit); ORCA keeps it clear behind."""
    escape_start_s: float = 0.3
    """A back-up that has not got going after this long is given up (blocked behind too)."""
    frustrated_deg: float = 25.0
    """A moving vehicle whose ORCA velocity is this far off its preferred one is refused its
    way (typically its turn towards its goal, by a vehicle beside it) ..."""
    frustrated_after_s: float = 2.0
    """... and frustrated once this has lasted this long. The lower-ranked one of it and the
    vehicle in its way then gives way (see ``frustrated_pairs``)."""
    frustrated_give_way_s: float = 4.0
    """How long the vehicle that gives way to a frustrated one stands (preferred velocity 0)
    so that the other can cross in front of it."""

    def __post_init__(self) -> None:
        for name in ("horizon_s", "wait_horizon_s", "keep_right_deg", "max_turn_deg",
                     "standing_speed_mps", "standing_lookahead_m", "goal_occupied_m",
                     "standing_max_turn_deg",
                     "blocked_pref_mps", "blocked_speed_mps", "escape_after_s", "escape_time_s",
                     "escape_speed_mps", "escape_start_s", "frustrated_deg",
                     "frustrated_after_s", "frustrated_give_way_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0")
        for name in ("clearance_m", "pass_clearance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0")
        if self.wait_horizon_s < self.horizon_s:
            raise ValueError("wait_horizon_s must be >= horizon_s")
        if self.keep_right_deg >= 90 or self.max_turn_deg >= 90:
            raise ValueError("keep_right_deg and max_turn_deg must be < 90")
        if self.frustrated_deg >= 180:
            raise ValueError("frustrated_deg must be < 180")


def choose_preferred(
    preferred: FloatArray,
    ref: FloatArray,
    yaw: FloatArray,
    velocity: FloatArray,
    disc_offsets: FloatArray,
    disc_radius: FloatArray,
    half_width: FloatArray,
    n_agents: int,
    rank: np.ndarray,
    neighbor_distance_m: float,
    right_clear: Callable[[np.ndarray, FloatArray], np.ndarray] | None,
    params: YieldParams,
) -> tuple[FloatArray, np.ndarray]:
    """Preferred velocities (A, 2) after the right-of-way rules, and per vehicle what it does:
    0 follows its path, 1 waits (gives way), 2 keeps right.

    Args:
        preferred: (A, 2) the path's preferred velocities of the A traffic vehicles.
        ref, yaw, velocity: (B, ...) reference points, headings and current reference-point
            velocities of all B bodies (the A vehicles first, then the passive ones).
        disc_offsets: (B, m) disc centres along each body's axis from its reference point.
        disc_radius: (B,) disc radii (with the tracking-error margin).
        half_width: (B,) half the footprint widths.
        rank: (A,) position of each vehicle in the order of way (0 goes first).
        right_clear: ``(agents (M,), angles (M,)) -> (M,) bool``: whether the corridor of
            each vehicle towards the absolute direction is free of static obstacles.
    """
    out = np.array(preferred, dtype=float, copy=True)
    action = np.zeros(n_agents, np.int64)
    if not params.enabled or n_agents == 0 or len(ref) < 2:
        return out, action
    na, nb = n_agents, len(ref)
    # Compiled (traffic/_kernels.py ``oncoming_ahead`` and ``give_way``, the same arithmetic
    # term by term); the numpy original is in tests/test_traffic.py, which checks that both
    # give the same bits.
    preferred = np.array(preferred, dtype=float, order="C")
    ref = np.array(ref, dtype=float, order="C")
    velocity = np.array(velocity, dtype=float, order="C")
    # Keep right: an oncoming body ahead, not yet clearly on the vehicle's left. Where the
    # others head: the vehicles by their own preferred velocities (also while they stand,
    # blocked), the passive bodies by their velocities.
    keep = np.nonzero(_kernels.oncoming_ahead(
        preferred, ref, velocity, np.array(half_width, dtype=float), na,
        float(neighbor_distance_m), float(params.pass_clearance_m), float(params.horizon_s)))[0]
    if len(keep):
        sp = np.hypot(preferred[keep, 0], preferred[keep, 1])
        base = np.arctan2(preferred[keep, 1], preferred[keep, 0])
        right = base - math.radians(params.keep_right_deg)
        if right_clear is not None:
            free = right_clear(keep, right)
            keep, right, sp = keep[free], right[free], sp[free]
        out[keep] = sp[:, None] * np.stack([np.cos(right), np.sin(right)], axis=1)
        action[keep] = 2
    # Give way: to higher-ranked vehicles (and the passive bodies, if asked), when waiting
    # lets them pass (judged further ahead: waiting must not merely postpone the meeting).
    order = np.concatenate([np.asarray(rank, dtype=np.int64),
                            np.full(nb - na, -1 if params.give_way_to_ego else na, np.int64)])
    wait = _kernels.give_way(
        preferred, out, ref, np.cos(yaw), np.sin(yaw), velocity,
        np.array(disc_offsets, dtype=float, order="C"),
        np.asarray(disc_radius + 0.5 * params.clearance_m, dtype=float),
        np.asarray(rank, dtype=np.int64), order, na, float(neighbor_distance_m),
        float(params.standing_speed_mps), float(params.horizon_s),
        float(params.wait_horizon_s))
    out[wait] = 0.0
    action[wait] = 1
    return out, action


def frustrated_pairs(
    preferred: FloatArray,
    chosen: FloatArray,
    speed: FloatArray,
    ref: FloatArray,
    yaw: FloatArray,
    velocity: FloatArray,
    disc_offsets: FloatArray,
    disc_radius: FloatArray,
    n_agents: int,
    rank: np.ndarray,
    neighbor_distance_m: float,
    wedge: FloatArray,
    frustrated_s: FloatArray,
    dt: float,
    params: YieldParams,
) -> tuple[FloatArray, np.ndarray]:
    """Who gives way in a frustrated pair: the seconds (A,) each vehicle has been frustrated
    after this step, and per vehicle the index of the vehicle it must give way to now (-1:
    none).

    ORCA lets two vehicles that each want to turn across the other's way drive on side by
    side for ever: each one's turn is refused by the other (both half-planes hold, both move,
    neither is blocked), and both drive away from their goals. Drivers settle that by
    priority: the one without the right of way stops so that the other can cross in front.
    A vehicle is refused its way when it moves (not slower than ``standing_speed_mps``), wants
    to go (preferred speed above ``blocked_pref_mps``) and its ORCA velocity ``chosen`` is
    more than ``frustrated_deg`` off the direction it would take alone (its ``preferred``
    one, turned into its ``wedge``); after ``frustrated_after_s`` of it
    the vehicle in its way is the traffic vehicle its preferred velocity would touch first
    within ``horizon_s`` (both translating, the vehicle in that free direction at its
    preferred speed, the other, a moving one, with its current ``velocity``). Of the
    two, the lower-ranked one gives way (the other one moves, so standing lets it pass; the
    two are often closer than the conflict clearance already, side by side, so no test of
    the kind ``choose_preferred`` makes would let them wait).

    Args:
        preferred, chosen: (A, 2) preferred and ORCA velocities of the traffic vehicles.
        speed: (A,) their signed speeds; ``frustrated_s`` (A,) the memory of the last step.
        wedge: (A,) the largest angle (rad) between the heading and the velocity of each
            vehicle's reference point (its tightest turn).
        ref, yaw, velocity, disc_offsets, disc_radius: as in ``choose_preferred`` (B bodies,
            the A traffic vehicles first).
    """
    na = n_agents
    sp = np.hypot(preferred[:, 0], preferred[:, 1])
    su = np.hypot(chosen[:, 0], chosen[:, 1])
    # The direction the vehicle would take alone: its preferred one, within its wedge.
    ang_p = np.arctan2(preferred[:, 1], preferred[:, 0])
    off_p = (ang_p - yaw[:na] + math.pi) % (2 * math.pi) - math.pi
    free_ang = yaw[:na] + np.clip(off_p, -wedge, wedge)
    free = sp[:, None] * np.stack([np.cos(free_ang), np.sin(free_ang)], axis=1)
    ang_u = np.arctan2(chosen[:, 1], chosen[:, 0])
    off_u = np.abs((ang_u - free_ang + math.pi) % (2 * math.pi) - math.pi)
    refused = ((sp > params.blocked_pref_mps) & (speed >= params.standing_speed_mps)
               & (su > 1e-9) & (off_u > math.radians(params.frustrated_deg)))
    frustrated = np.where(refused, frustrated_s + dt, 0.0)
    give_way = np.full(na, -1, np.int64)
    due = np.nonzero(frustrated >= params.frustrated_after_s)[0]
    if len(due) == 0 or na < 2:
        return frustrated, give_way
    heading = np.stack([np.cos(yaw[:na]), np.sin(yaw[:na])], axis=1)
    discs = ref[:na, None, :] + disc_offsets[:na, :, None] * heading[:, None, :]
    radius = disc_radius[:na] + 0.5 * params.clearance_m
    own = np.zeros((na, 2))
    own[due] = free[due]
    t_go = _contact_times(discs, radius, na, own, velocity[:na], params.horizon_s)
    gap = np.hypot(*(ref[None, :na] - ref[:na, None]).transpose(2, 0, 1))
    t_go[gap > neighbor_distance_m] = np.inf
    t_go[np.arange(na), np.arange(na)] = np.inf
    # Only a moving vehicle can cross in front; a standing one is a case for the escape.
    t_go[:, np.abs(speed) < params.standing_speed_mps] = np.inf
    for a in due.tolist():  # in index order: deterministic
        b = int(np.argmin(t_go[a]))
        if not math.isfinite(t_go[a, b]):
            continue
        loser, winner = (a, b) if rank[a] > rank[b] else (b, a)
        if give_way[winner] >= 0:
            continue
        give_way[loser] = winner
        frustrated[[a, b]] = 0.0
    return frustrated, give_way


def _contact_times(discs: FloatArray, radius: FloatArray, na: int, own_velocity: FloatArray,
                   velocity: FloatArray, horizon_s: float) -> FloatArray:
    """(A, B) earliest time (s) at which vehicle a, moving with ``own_velocity[a]``, and body
    b, moving with ``velocity[b]``, touch while closing in (discs translating); ``inf`` when
    not within the horizon."""
    rel_p = discs[None, :, None, :, :] - discs[:na, None, :, None, :]  # (A, B, m, m, 2)
    rel_v = (velocity[None, :, :] - own_velocity[:, None, :])[:, :, None, None, :]
    reach = (radius[:na, None] + radius[None, :])[:, :, None, None]
    pw = np.einsum("...j,...j->...", rel_p, rel_v)
    ww = np.einsum("...j,...j->...", rel_v, rel_v)
    pp = np.einsum("...j,...j->...", rel_p, rel_p)
    inside = pp <= reach * reach
    disc = pw * pw - ww * (pp - reach * reach)
    safe_ww = np.where(ww > 1e-12, ww, 1.0)
    t_hit = (-pw - np.sqrt(np.maximum(disc, 0.0))) / safe_ww
    hits = (~inside) & (disc >= 0) & (ww > 1e-12) & (t_hit >= 0) & (t_hit <= horizon_s)
    closing = inside & (pw < 0)
    t = np.where(closing, 0.0, np.where(hits, t_hit, np.inf))
    return np.asarray(t.reshape(t.shape[0], t.shape[1], -1).min(axis=2))
