"""Pre-grasp rotation with caging grasps (paper Section III-A; Diankov et al. 2008).

Randomized A* over nodes (q, theta, k): arm configuration q [rad], object yaw theta [rad] about
its pivot, and the index k of the caging grasp (:mod:`.caging`) the hand holds, so the hand is
at ``T_world_object(theta) @ T_object_grasp[k]``.

- Start nodes: caging grasps at theta_i with a collision-free IK solution (the few nearest
  ``q_reference`` per grasp) at which the approach's hand (``config.APPROACH_PRESHAPES``, half
  closed) is collision-free too and closes to the cage without its fingers sweeping through
  anything (the approach arrives in it: a hand that came in curled would have to pass
  through the handle), g = 0; grasps are tried nearest the hand's pose at ``q_reference``
  first, until ``start_grasps`` of them gave starts. The starts are made lazily, a batch of
  grasps at a time (:class:`.steps.StartFeed`): the next batch only when no start is left on
  the open list and every open node is no better than a start.
- Successors: ``theta_samples`` steps of ``theta_step_deg`` +- ``theta_spread_deg`` (uniform)
  toward the goal, never past it; for each, the current grasp and up to ``grasp_candidates - 1``
  random grid neighbours of it; IK seeded at q, the nearest ``ik_solutions`` solutions tried in
  order, the first one whose max joint step is <= ``max_joint_step_rad`` and whose motion is
  valid is the child. If no step gives a child, the steps are halved (down to
  ``min_theta_step_deg``). Plus ``regrasp_candidates`` in-place re-grasps: a neighbouring grasp
  at the same theta (the hand slides/rolls within the cage while the object stands still).
- Motion validity: q and theta interpolated together every ``interpolation_step_rad`` of joint
  motion / ``interpolation_theta_deg`` of object turn; at every point the turning object does
  not hit the world except its support, the arm and hand (cage preshape) hit neither the world
  nor the object (the hand cages without penetrating), no self-collision, and the handle is
  still caged: the handle point inside the cage volume and the hand in the grid cell of a kept
  caging grasp, on the bar within the hand perturbation the caging test verified
  (:class:`.caging_candidates.KeptCells`).
- Final check (lazy): the edge into a node is collision-checked again every
  ``verify_step_rad`` / ``verify_theta_deg`` (finer where the hand skims furniture) when the
  node is expanded or reached as the goal; a failing edge kills its node and the search goes
  on from the open list, so every returned edge passed it.
- Goal: a node at theta_t at which the hand can open for the reach that follows (the open
  hand and the fingers' sweep to it touching neither the world nor the object at theta_t); a
  goal node where it cannot is searched on from (re-grasps at theta_t) instead. Without this the reach refused 13 of the
  first 52 pregrasp trials of the grid: F3 opening into the table under the skillet's handle.
- Cost g: accumulated joint-space (L2) distance; heuristic h = heuristic_weight * |theta -
  theta_goal|; a closed set on (theta in 1 deg bins, k, q in max_joint_step_rad cells).

Caging preshapes: the search runs with the caging set of each of ``hand_preshapes`` in turn
('cage', then 'spread_cage'), and the first that turns the object is the result
(``RotationResult.hand_preshape``); a preshape change during the turn is not modelled.

The search turns the shortest way by default; ``direction='both'`` retries the long way round
(with its own expansion budget) if the shortest way exhausts its expansions. Object angles on the
returned path are unwrapped (continuous) from theta_i, so the last one equals theta_t modulo 2 pi.
"""
from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from wam_description.scene import ObjectModel
from wam_description.scene.geometry import same_angle, wrap_angle

from pregrasp_planner.config_checks import finite_vector
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.rotation.cageable import cageable_at, uncageable_stretch
from pregrasp_planner.planners.rotation.caging import CagingSet
from pregrasp_planner.planners.rotation.config import APPROACH_PRESHAPES, STAGE, RotationConfig
from pregrasp_planner.planners.rotation.steps import (RELEASE_PRESHAPE, Node, RotationSteps,
                                                      RotationWorld, StartFeed, densify,
                                                      rotation_world)
from pregrasp_planner.polling import StopPoll

__all__ = ["RotationResult", "plan_caging_rotation", "warm_rotation"]

Progress = Callable[[float, str], None]


@dataclass(frozen=True, eq=False)
class RotationResult:
    """A caging rotation.

    Attributes:
        path: (n, 7) arm configurations [rad], n >= 1: the search's nodes and every point
            between them that was checked, so consecutive points differ by at most
            ``interpolation_step_rad`` (max-norm) and ``interpolation_theta_deg`` of turn.
        object_thetas: (n,) object yaw at every point [rad], unwrapped: [0] = theta_i,
            [-1] = theta_t (mod 2 pi), monotonic.
        grasp_indices: (n,) caging grasp (index into ``caging_set``) the hand is at, exactly on
            the nodes; between nodes the hand moves from one grasp to the next, and the point
            carries the earlier one.
        T_object_grasp: (n, 4, 4) those grasps' poses in the object frame.
        waypoint_indices: rows of ``path`` that are search nodes (edges between them are at
            most ``max_joint_step_rad``).
        expansions: nodes expanded.
        planning_time_s: wall clock [s], caging set and start search included.
        start_configurations: (m, 7) the collision-free caging configurations at theta_i the
            search made as starts (lazily, at most ``RotationConfig.start_grasps`` grasps'
            worth); ``path[0]`` is one of them (``start_index``).
        start_index: row of ``start_configurations`` the path starts from.
        caging_set: the object's caging grasps.
    """

    path: np.ndarray
    object_thetas: np.ndarray
    grasp_indices: np.ndarray
    T_object_grasp: np.ndarray
    waypoint_indices: np.ndarray
    expansions: int
    planning_time_s: float
    start_configurations: np.ndarray
    start_index: int
    caging_set: CagingSet

    @property
    def hand_preshape(self) -> str:
        """The caging preshape the hand holds during the rotation."""
        return self.caging_set.preshape

    @property
    def approach_preshape(self) -> str:
        """The hand shape of the approach to ``path[0]``, closed to ``hand_preshape`` there."""
        return APPROACH_PRESHAPES[self.caging_set.preshape]


class _Search(RotationSteps):
    """One direction of the randomized A* (module docstring) over the states and steps of
    :class:`.steps.RotationSteps`."""

    #: Popped nodes whose edge from their parent failed the final dense check.
    rejected_edges: int = 0
    #: Goal nodes at which the hand could not open for the reach (searched on from).
    shut_goals: int = 0

    def run(self, feed: StartFeed, theta_i: float, theta_goal: float,
            rng: np.random.Generator, should_stop: Callable[[], bool] | None,
            progress: Callable[[float, str], None] | None) -> tuple[Node | None, int, float]:
        """A* from the feed's start nodes (more made as needed); (goal node or None,
        expansions, best theta reached)."""
        cfg = self.cfg
        sign = 1.0 if theta_goal >= theta_i else -1.0
        total = abs(theta_goal - theta_i)
        open_list: list[tuple[float, int, Node]] = []
        counter = 0
        f_start = cfg.heuristic_weight * total
        open_starts = 0  # start nodes pushed and not popped yet

        def push(node: Node) -> None:
            nonlocal counter
            f = node.g + cfg.heuristic_weight * abs(theta_goal - node.theta)
            heapq.heappush(open_list, (f, counter, node))
            counter += 1

        def push_starts(batch: list[tuple[np.ndarray, int]]) -> None:
            nonlocal open_starts
            for q, k in batch:
                push(Node(q, theta_i, k, 0.0, None))
            open_starts += len(batch)

        push_starts(feed.starts)
        closed: set[tuple] = set()
        expansions = 0
        best = theta_i
        poll = StopPoll(STAGE, should_stop)
        while True:
            while open_starts == 0 and not feed.exhausted and (
                    not open_list or open_list[0][0] >= f_start):
                push_starts(feed.more())
            if not open_list:
                break
            poll()  # also while nodes are skipped or rejected
            _, _, node = heapq.heappop(open_list)
            if node.parent is None:
                open_starts -= 1
            if node.theta == theta_goal:
                if not self.hand_opens(node.q, theta_goal):
                    # The reach could not start here: search on (regrasps at the goal)
                    self.shut_goals += 1
                elif self.path_verified(node):
                    return node, expansions, theta_goal
                else:
                    self.rejected_edges += 1
                    continue
            key = (round(math.degrees(node.theta) / cfg.closed_theta_deg), node.k,
                   tuple(np.floor(node.q / cfg.closed_q_rad).astype(int)))
            if key in closed:
                continue
            if expansions >= cfg.max_expansions:
                break
            # Lazy: the edge into a node is checked densely only when the node is expanded
            # (its parent's edge already was), so no work goes into subtrees of a grazing edge.
            if not self.path_verified(node):
                self.rejected_edges += 1
                continue
            closed.add(key)
            expansions += 1
            if abs(node.theta - theta_i) > abs(best - theta_i):
                best = node.theta
            for child in self.successors(node, theta_goal, sign, rng):
                push(child)
            if progress is not None:
                done = abs(best - theta_i) / total if total > 0 else 1.0
                progress(min(done, 1.0), f"expansion {expansions}/{cfg.max_expansions}: "
                                         f"theta {math.degrees(best):.1f} deg")
        return None, expansions, best


def _check_theta(name: str, value: float) -> float:
    v = float(value) if isinstance(value, (int, float)) else math.nan
    if not math.isfinite(v):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL, f"{name} must be finite, got {value}")
    return v



def _feasible_starts(search: _Search, world: RotationWorld, obj: ObjectModel, theta_i: float,
                     theta_t: float, q_ref: np.ndarray, poll: Callable[[], None]
                     ) -> tuple[StartFeed, float]:
    """(the start feed, holding its first batch of starts, and the shortest turn theta_t -
    theta_i wrapped into [-pi, pi) [rad]); typed errors when the object collides at either end
    or no caging configuration exists at either end (a turn of ~0 needs none at theta_t).
    ``poll`` (the cancel check, which raises) is called per caging grasp."""
    cfg, n_grasps = search.cfg, len(search.cs)
    for label, th in (("theta_i", theta_i), ("theta_t", theta_t)):
        if world.checker.object_collides(obj.name, obj.T_world_object(th)):
            raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                                f"{obj.name!r} collides with the world at {label} = "
                                f"{math.degrees(th):.1f} deg")
    feed = StartFeed(search, theta_i, q_ref, cfg.start_solutions_per_grasp, cfg.start_grasps,
                     poll)
    if not feed.more():
        raise PlanningError(STAGE, ErrorCode.NOT_CAGEABLE,
                            f"no collision-free {search.cs.preshape!r} caging configuration "
                            f"at theta_i = {math.degrees(theta_i):.1f} deg that the "
                            f"{APPROACH_PRESHAPES[search.cs.preshape]!r} hand can arrive at and "
                            f"close from ({n_grasps} caging grasps)")
    delta = float(wrap_angle(theta_t - theta_i))
    if not same_angle(theta_t, theta_i) and cageable_at(search, theta_t, q_ref, poll) is None:
        raise PlanningError(STAGE, ErrorCode.NOT_CAGEABLE,
                            f"no collision-free {search.cs.preshape!r} caging configuration "
                            f"at theta_t = {math.degrees(theta_t):.1f} deg ({n_grasps} caging "
                            f"grasps)")
    return feed, delta


def _search_turns(search: _Search, feed: StartFeed, theta_i: float,
                  delta: float, seed: int, q_ref: np.ndarray, poll: Callable[[], None],
                  should_stop: Callable[[], bool] | None, progress: Progress | None
                  ) -> tuple[Node | None, int, list[str], bool]:
    """The A* toward theta_i + delta and, with ``direction='both'``, then the long way round,
    each unless its way crosses a stretch no step can cross (:mod:`.cageable`); (goal node
    or None, expansions over all searches, one line per failed or skipped turn, whether any
    search ran)."""
    goals = [theta_i + delta]
    if search.cfg.direction == "both" and not same_angle(delta, 0.0):
        goals.append(theta_i + delta - math.copysign(2.0 * math.pi, delta))
    rng = np.random.default_rng(seed)
    expansions, details, searched = 0, [], False
    for goal in goals:
        if abs(goal - theta_i) <= 1e-12:
            q, k = feed.starts[0]
            return Node(q, theta_i, k, 0.0, None), expansions, details, True
        stretch = uncageable_stretch(search, theta_i, goal, q_ref, poll)
        if stretch is not None:
            cfg = search.cfg
            details.append(f"turning {math.degrees(goal - theta_i):+.1f} deg: no caging "
                           f"configuration from {math.degrees(stretch[0]):.1f} to "
                           f"{math.degrees(stretch[1]):.1f} deg on the way (sampled every "
                           f"{cfg.min_theta_step_deg:g} deg), wider than a step of the search "
                           f"({cfg.max_step_deg:g} deg): not searched")
            continue
        searched = True
        goal_node, n, best = search.run(feed, theta_i, goal, rng, should_stop, progress)
        expansions += n
        if goal_node is not None:
            return goal_node, expansions, details, True
        # Budget spent, or every caged state reachable from the starts expanded (then more
        # expansions would not help: no caged motion leads further).
        ran_out = "expansion budget spent" if n >= search.cfg.max_expansions else \
            "no unexpanded caged state left"
        details.append(f"turning {math.degrees(goal - theta_i):+.1f} deg: {n} expansions "
                       f"({ran_out}), best theta {math.degrees(best):.1f} deg "
                       f"({math.degrees(abs(best - theta_i)):.1f} of "
                       f"{math.degrees(abs(goal - theta_i)):.1f} deg; "
                       f"{search.rejected_edges} edges failed the dense check; at "
                       f"{search.shut_goals} goal nodes the hand could not open)")
    return None, expansions, details, searched


def plan_caging_rotation(ctx: PlanningContext, object_name: str, theta_i: float,
                         theta_t: float, *, config: RotationConfig | None = None,
                         seed: int = 0, q_reference: np.ndarray | None = None,
                         should_stop: Callable[[], bool] | None = None,
                         progress: Progress | None = None) -> RotationResult:
    """Turn ``object_name`` about its pivot from theta_i to theta_t [rad] with caging grasps.

    Args:
        q_reference: (7,) configuration [rad] the start configurations should be near (the
            arm's current one: it shortens the approach); default ``ctx.wam.q_home``.
        seed: seeds the random theta steps and neighbour picks (deterministic per seed).
        should_stop: polled (every <= 50 ms) during the caging-set computation and the
            search; True raises ``PlanningCanceled``.
        progress: called with (fraction of the turn done, text) after every expansion.
    Raises:
        PlanningError: INVALID_GOAL (non-finite angle or bad q_reference, or the object collides
            with the world at theta_i/theta_t), UNKNOWN_OBJECT, NOT_CAGEABLE (no caging grasp,
            or none with a collision-free configuration at theta_i / at theta_t / over a
            stretch of the way wider than a step of the search (:mod:`.cageable`): the reason
            says which), EXPANSIONS_EXHAUSTED (reason and details give the best theta reached),
            CANCELED.
    """
    start_time = time.perf_counter()
    config = config or RotationConfig()
    theta_i = _check_theta("theta_i", theta_i)
    theta_t = _check_theta("theta_t", theta_t)
    obj = ctx.object(object_name, STAGE)
    q_ref = ctx.wam.q_home if q_reference is None else \
        finite_vector(q_reference, "q_reference", 7, STAGE)
    world = rotation_world(ctx)
    poll = StopPoll(STAGE, should_stop)
    failures: list[PlanningError] = []
    for preshape in config.hand_preshapes:  # a fallback over preshapes (RotationConfig)
        try:
            return _rotate_in(ctx, obj, world, preshape, theta_i, theta_t, q_ref, config, seed,
                              poll, should_stop, progress, start_time)
        except PlanningError as err:
            if err.code not in (ErrorCode.NOT_CAGEABLE, ErrorCode.EXPANSIONS_EXHAUSTED):
                raise  # the goal itself is bad (or canceled): no other preshape helps
            failures.append(err)
    exhausted = [e for e in failures if e.code == ErrorCode.EXPANSIONS_EXHAUSTED]
    code = ErrorCode.EXPANSIONS_EXHAUSTED if exhausted else ErrorCode.NOT_CAGEABLE
    lines = tuple(f"{p}: {e.reason}" for p, e in zip(config.hand_preshapes, failures))
    first = (exhausted or failures)[0]
    # One detail line per search, or the preshape's reason where it never searched.
    raise PlanningError(STAGE, code, "; ".join(lines) if len(lines) > 1 else first.reason,
                        tuple(f"{p}: {d}" for p, e in zip(config.hand_preshapes, failures)
                              for d in (e.details or (e.reason,))))


def _rotate_in(ctx: PlanningContext, obj: ObjectModel, world: RotationWorld, preshape: str,
               theta_i: float, theta_t: float, q_ref: np.ndarray, config: RotationConfig,
               seed: int, poll: StopPoll, should_stop: Callable[[], bool] | None,
               progress: Progress | None, start_time: float) -> RotationResult:
    """:func:`plan_caging_rotation` with the caging set of one hand preshape."""
    cs = world.caging_set(ctx, obj, config.caging, poll, preshape)
    if len(cs) == 0:
        raise PlanningError(STAGE, ErrorCode.NOT_CAGEABLE,
                            f"no {preshape!r} caging grasp on the handle of {obj.name!r} passes "
                            f"the caging test ({cs.num_candidates} candidates)")
    search = _Search(ctx, obj, cs, config, world)
    feed, delta = _feasible_starts(search, world, obj, theta_i, theta_t, q_ref, poll)
    goal_node, expansions, details, searched = _search_turns(
        search, feed, theta_i, delta, seed, q_ref, poll, should_stop, progress)
    if goal_node is None and not searched:
        raise PlanningError(STAGE, ErrorCode.NOT_CAGEABLE,
                            f"no {preshape!r} caging rotation of {obj.name!r} from "
                            f"{math.degrees(theta_i):.1f} to {math.degrees(theta_t):.1f} deg "
                            f"can exist; {details[-1]}", tuple(details))
    if goal_node is None:
        raise PlanningError(STAGE, ErrorCode.EXPANSIONS_EXHAUSTED,
                            f"no {preshape!r} caging rotation of {obj.name!r} from "
                            f"{math.degrees(theta_i):.1f} to {math.degrees(theta_t):.1f} deg "
                            f"(at most {config.max_expansions} expansions); {details[-1]}",
                            tuple(details))
    path, thetas, ks, waypoints = densify(search, goal_node)
    start_qs = feed.configurations
    start_index = int(np.flatnonzero(np.all(start_qs == path[0], axis=1))[0])
    return RotationResult(path, thetas, ks, cs.T_object_grasp[ks], waypoints, expansions,
                          time.perf_counter() - start_time, start_qs, start_index, cs)


def warm_rotation(ctx: PlanningContext, object_name: str,
                  config: RotationConfig | None = None) -> int:
    """Load ``object_name``'s caging sets (every preshape of ``config``) and build the coarse
    shapes of the hand sweeps the rotation checks (the approach's hand closing to each cage,
    each cage opening for the reach) into the context now, so that its first rotation does not
    pay for them: ~1-2 s on a new context, most of it ~50 sweep shapes at ~35 ms each. Returns
    how many sweep shapes were built. Raises UNKNOWN_OBJECT (and the caging set's errors)."""
    config = config or RotationConfig()
    obj = ctx.object(object_name, STAGE)
    world = rotation_world(ctx)
    built = 0
    for preshape in config.hand_preshapes:
        world.caging_set(ctx, obj, config.caging, None, preshape)
        for other in (APPROACH_PRESHAPES[preshape], RELEASE_PRESHAPE):
            built += ctx.hand_sweep(preshape, other).build_coarse_shapes()
    return built
