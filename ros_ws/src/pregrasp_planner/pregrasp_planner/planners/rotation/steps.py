"""The states and steps the caging rotation (:mod:`.planner`) searches: its graph, not the search.

A state is (q, theta, k): arm configuration q [rad], object yaw theta [rad] about its pivot and
the caging grasp k (:mod:`.caging`) the hand is at. This module holds which states and steps
are valid and which steps follow a node; :mod:`.planner` holds the randomized A* over them, its
settings and the public queries (the module docstring there describes the whole algorithm).

- :class:`RotationWorld`, :func:`rotation_world`: per-context cage-preshape checker, hand pose
  and caging sets.
- :class:`RotationSteps`: state validity (handle caged, object and arm collision-free), edge
  interpolation and validity, IK candidates for a grasp at theta, the start states (made lazily
  by :class:`StartFeed`), and the successors of a node (theta steps, neighbouring grasps,
  in-place re-grasps).
- :class:`Node`, :func:`densify`: search nodes, and a node chain as the exact polyline that was
  validated.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from wam_description.scene import ObjectModel
from wam_description.scene import geometry as geo

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.collision.dense_check import segment_clear, segment_samples
from pregrasp_planner.collision.hand_sweep import HandSweep
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.kinematics.forward import GraspFrameFK
from pregrasp_planner.planners.rotation.caging import CAGE_PRESHAPE, CagingSet, handle_point
from pregrasp_planner.planners.rotation.caging_cache import load_or_compute_caging_set
from pregrasp_planner.planners.reach.config import ReachConfig
from pregrasp_planner.planners.rotation.config import (APPROACH_PRESHAPES, CagingConfig,
                                                       RotationConfig)

__all__ = ["Node", "RELEASE_PRESHAPE", "RotationWorld", "rotation_world", "RotationSteps",
           "StartFeed", "densify"]

#: The hand after the rotation: it opens for the reach (``ReachConfig.hand_preshape``).
RELEASE_PRESHAPE = ReachConfig().hand_preshape
#: Caging grasps whose IK the start search solves in one batch, and the start nodes one batch
#: of the lazy start search adds (:class:`StartFeed`; the few grasps past the last one it
#: needs are solved for nothing).
START_IK_BATCH = 8


@dataclass
class Node:
    """A search node: state (q, theta, k), cost g from the start, parent (None at a start)."""

    q: np.ndarray
    theta: float
    k: int
    g: float
    parent: "Node | None"
    #: The edge from parent passed the final dense check (see RotationSteps.edge_verified).
    verified: bool = False
    #: The edge from parent failed it: no path through this node is returned.
    dead: bool = False


class RotationWorld:
    """Per-context state: a caging-preshape checker of our own (the shared one stays 'open';
    :class:`RotationSteps` sets it to its caging set's preshape), the hand pose's forward
    kinematics, and the caging sets by (object name, config, preshape)."""

    def __init__(self, ctx: PlanningContext) -> None:
        self.checker = CollisionChecker(ctx.wam, ctx.scene, CAGE_PRESHAPE)
        self.grasp_fk = GraspFrameFK(ctx.wam.model)
        self.caging_sets: dict[tuple[str, CagingConfig, str], CagingSet] = {}

    def caging_set(self, ctx: PlanningContext, obj: ObjectModel, cfg: CagingConfig,
                   poll: Callable[[], None] | None = None,
                   preshape: str = CAGE_PRESHAPE) -> CagingSet:
        """The caging set of ``obj`` in ``preshape`` (computed once per context; ``poll`` is
        the cancel check of a computation, which raises)."""
        key = (obj.name, cfg, preshape)
        if key not in self.caging_sets:
            self.caging_sets[key] = load_or_compute_caging_set(ctx.wam, obj, cfg, poll=poll,
                                                               preshape=preshape)
        return self.caging_sets[key]


_WORLDS: "weakref.WeakKeyDictionary[PlanningContext, RotationWorld]" = \
    weakref.WeakKeyDictionary()


def rotation_world(ctx: PlanningContext) -> RotationWorld:
    """The context's :class:`RotationWorld` (made on first use, kept while the context lives)."""
    w = _WORLDS.get(ctx)
    if w is None:
        w = RotationWorld(ctx)
        _WORLDS[ctx] = w
    return w


class RotationSteps:
    """One rotation query's states and steps: validity of caged states and of the interpolated
    motions between them, IK candidates, start states and successors (module docstring of
    :mod:`.planner`)."""

    def __init__(self, ctx: PlanningContext, obj: ObjectModel, cs: CagingSet,
                 config: RotationConfig, world: RotationWorld) -> None:
        self.ctx, self.obj, self.cs, self.cfg, self.w = ctx, obj, cs, config, world
        if world.checker.hand_preshape != cs.preshape:  # geometry cached per preshape: cheap
            world.checker.set_hand_preshape(cs.preshape)
        # Caged: the hand in a kept grasp's grid cell, on the bar within the tolerance the
        # caging test perturbed the hand by (caging_candidates.KeptCells).
        self.cells = cs.cells(config.caging.hand_offset_m + 1e-9,
                              math.radians(config.caging.hand_tilt_deg) + 1e-9)
        self.volume = cs.cage_volume
        # The object's turn about its pivot clear of everything but its support at every yaw
        # (true in all four scenes): then its per-state check (python-fcl, ~70 us, 17 % of a
        # rotation's time) cannot fail and is skipped.
        self.turn_clear = world.checker.object_turn_clear(obj.name)

    def state_valid(self, q: np.ndarray, theta: float) -> bool:
        """Object at theta free of the world but its support; arm + caging hand free of the
        world and the object; handle still caged by the hand at q (:meth:`caged`)."""
        return bool(self.caged(q[None], np.array([theta]))[0]) and self.collision_free(q, theta)

    def caged(self, Q: np.ndarray, thetas: np.ndarray) -> np.ndarray:
        """(m,) bool: the handle caged by the hand at each Q (m, 7) with the object at thetas
        (m,): the hand in the cell of a kept caging grasp
        (:class:`.caging_candidates.KeptCells`) and the handle point inside the cage volume.
        Numpy over all m at once (an edge's interpolation points): one pose at a time it was
        ~90 us a state, more than the collision check."""
        fk = self.w.grasp_fk
        T_wg = np.array([fk.T_world_grasp(q) for q in Q])
        T_og = geo.invert_pose(self.obj.T_world_object(np.asarray(thetas, dtype=float))) @ T_wg
        ok = np.asarray(self.cells.contains(T_og), dtype=bool)
        p_object = np.concatenate([handle_point(self.obj, T_og), np.ones((len(Q), 1))], axis=1)
        p_grasp = np.einsum("mij,mj->mi", geo.invert_pose(T_og), p_object)[:, :3]
        return ok & self.volume.contains(p_grasp)

    def hand_opens(self, q: np.ndarray, theta: float) -> bool:
        """The reach can start here: at q, with the object at theta, the hand opens from the
        caging preshape to ``RELEASE_PRESHAPE`` touching neither the world nor the object,
        open hand and every shape of the fingers' sweep (no part of the hand may touch a free
        object, issue 13)."""
        return self._hand_moves(q, theta, RELEASE_PRESHAPE)

    def hand_arrives(self, q: np.ndarray, theta: float) -> bool:
        """A turn can start here: the approach's hand (:data:`.config.APPROACH_PRESHAPES`)
        is collision-free at q, with the object at theta, and closes to the cage touching
        nothing (the approach comes in with it)."""
        return self._hand_moves(q, theta, self.approach_preshape)

    @property
    def approach_preshape(self) -> str:
        return APPROACH_PRESHAPES[self.cs.preshape]

    def _hand_moves(self, q: np.ndarray, theta: float, shape: str) -> bool:
        """The sweep between ``shape`` and the cage clear at q, the object at theta (both
        end shapes included: the sweep checks ``shape`` itself first)."""
        sweep = self._sweep(shape)
        sweep.set_object_pose(self.obj.name, self.obj.T_world_object(theta))
        return sweep.clear(q)

    def _sweep(self, shape: str) -> HandSweep:
        """The fingers' sweep between ``shape`` and this caging set's preshape."""
        return self.ctx.hand_sweep(self.cs.preshape, shape)

    def collision_free(self, q: np.ndarray, theta: float) -> bool:
        """Object at theta free of the world but its support; arm and caging hand free of the
        world and the object. Leaves the arm placed at q."""
        chk, T_world_object = self.w.checker, self.obj.T_world_object(theta)
        if self.turn_clear:
            chk.set_object_pose(self.obj.name, T_world_object)
        elif chk.object_collides(self.obj.name, T_world_object, ignore_support=True):
            return False
        return chk.is_valid(q)

    def edge_verified(self, a: Node, b: Node) -> bool:
        """The final dense check of edge a -> b, every ``verify_step_rad`` (max-norm) /
        ``verify_theta_deg`` and finer where the hand skims furniture (:mod:`.dense_check`).
        Collisions only: the caging conditions change smoothly and were checked at every
        interpolation point; grazes of a fingertip on the table between them were not."""
        cfg = self.cfg
        dq, dth = b.q - a.q, b.theta - a.theta
        n = segment_samples(max(float(np.max(np.abs(dq))) / cfg.verify_step_rad,
                                abs(dth) / math.radians(cfg.verify_theta_deg)), 1.0)
        return segment_clear(lambda s: self.collision_free(a.q + s * dq, a.theta + s * dth),
                             self.w.checker.near_obstacle, n)

    def path_verified(self, node: Node) -> bool:
        """True if every edge from a start to node passes :meth:`edge_verified` (each edge is
        checked once; a failing edge marks its node dead, and with it every path through it)."""
        chain = []
        while node.parent is not None and not node.verified:
            if node.dead:
                return False
            chain.append(node)
            node = node.parent
        for child in reversed(chain):
            if not self.edge_verified(child.parent, child):
                child.dead = True
                return False
            child.verified = True
        return True

    def motion_valid(self, q0: np.ndarray, th0: float, q1: np.ndarray, th1: float) -> bool:
        """Every interpolated (q, theta) after the start is valid, far end first (cheap
        rejection), then the rest in order."""
        n = self.segments(q0, th0, q1, th1)
        s = np.arange(1, n + 1) / n
        Q, thetas = q0 + s[:, None] * (q1 - q0), th0 + s * (th1 - th0)
        if not self.caged(Q, thetas).all():
            return False
        return all(self.collision_free(Q[i - 1], float(thetas[i - 1]))
                   for i in [n] + list(range(1, n)))

    def segments(self, q0: np.ndarray, th0: float, q1: np.ndarray, th1: float) -> int:
        """Number of interpolation intervals of an edge (the checked points are its ends)."""
        cfg = self.cfg
        n = max(float(np.max(np.abs(q1 - q0))) / cfg.interpolation_step_rad,
                abs(th1 - th0) / math.radians(cfg.interpolation_theta_deg))
        return max(1, math.ceil(n - 1e-9))

    def pose(self, theta: float, k: int) -> np.ndarray:
        return self.obj.T_world_object(theta) @ self.cs.T_object_grasp[k]

    def configurations(self, theta: float, k: int, q_seed: np.ndarray, count: int,
                       arrive_open: bool = False) -> np.ndarray:
        """Up to ``count`` valid IK solutions for grasp k at theta, nearest to q_seed first;
        with ``arrive_open`` only those the approach can arrive at (:meth:`hand_arrives`)."""
        (sols,) = self._ik_candidates([(theta, k)], q_seed, arrive_open)
        return self._kept(sols, theta, count, arrive_open)

    def first_configured(self, theta: float, ks: list[int], q_seed: np.ndarray) -> int | None:
        """The first grasp of ``ks`` with a valid configuration at theta (the first k whose
        :meth:`configurations` (theta, k, q_seed, 1) is not empty), the IK of all of them in
        one batch; None if none has one."""
        for k, sols in zip(ks, self._ik_candidates([(theta, k) for k in ks], q_seed)):
            if len(self._kept(sols, theta, 1, False)):
                return k
        return None

    def _ik_candidates(self, steps: list[tuple[float, int]], q_seed: np.ndarray,
                       arrive_open: bool = False, max_solutions: int | None = None
                       ) -> list[np.ndarray]:
        """Per (theta, grasp k) of ``steps``, the IK solutions nearest q_seed first (at most
        ``max_solutions``), or none where the hand alone already hits the world (with
        ``arrive_open``: or the fingers cannot close to the cage there). The IK of all of
        them is one batch: the same solutions as one call each, for about half the time (a
        call's fixed cost is most of its 1.3 ms)."""
        poses = [self.pose(theta, k) for theta, k in steps]
        # The object is not placed at theta yet (state_valid does that): a pre-check of the
        # world only; the hand against the object is state_valid's.
        live = [i for i, T in enumerate(poses)
                if not self.w.checker.hand_collides(T, ignore_objects=(self.obj.name,))
                and not (arrive_open and self._sweep(self.approach_preshape).hand_blocked(
                    T, ignore_objects=(self.obj.name,)))]
        out = [np.zeros((0, 7)) for _ in steps]
        if live:
            solved = self.ctx.ik.solve_batch(np.array([poses[i] for i in live]),
                                             q_seeds=q_seed, free_step_rad=self.cfg.ik_free_step_rad,
                                             max_solutions=max_solutions)
            for i, sols in zip(live, solved):
                out[i] = sols
        return out

    def _kept(self, sols: np.ndarray, theta: float, count: int, arrive_open: bool) -> np.ndarray:
        """The first ``count`` of ``sols`` (one grasp's IK solutions at theta) that are valid."""
        kept = []
        for q in sols:
            # The IK puts the hand on grasp k itself (to 1e-9 m / rad), in its own kept cell
            # with the handle in the cage: of state_valid only the collision test can fail.
            if self.collision_free(q, theta) and (not arrive_open or self.hand_arrives(q, theta)):
                kept.append(q)
                if len(kept) >= count:
                    break
        return np.array(kept).reshape(-1, 7)

    def grasp_order(self, theta: float, q_reference: np.ndarray) -> np.ndarray:
        """Caging grasp indices, the one nearest the hand's pose at q_reference first (at
        theta [rad]; distance = position [m] + 0.1 m per rad of rotation), ties by index."""
        T_ref = self.w.grasp_fk.T_world_grasp(q_reference)
        T = self.obj.T_world_object(theta) @ self.cs.T_object_grasp
        pos = np.linalg.norm(T[:, :3, 3] - T_ref[:3, 3], axis=1)
        cos = (np.einsum("ij,nij->n", T_ref[:3, :3], T[:, :3, :3]) - 1.0) / 2.0
        return np.argsort(pos + 0.1 * np.arccos(np.clip(cos, -1.0, 1.0)), kind="stable")

    def start_batches(self, theta: float, q_reference: np.ndarray, per_grasp: int,
                      poll: Callable[[], None] = lambda: None, max_grasps: int | None = None
                      ) -> Iterator[list[tuple[np.ndarray, int]]]:
        """Start nodes' (q, k) at theta, a batch per START_IK_BATCH caging grasps of
        :meth:`grasp_order`: each grasp's valid IK solutions (``per_grasp`` nearest
        q_reference), until ``max_grasps`` grasps (default: all) gave some; within a batch
        nearest to q_reference first (a batch may be empty). ``poll`` (a cancel check that
        raises) is called per caging grasp."""
        found = 0
        order = self.grasp_order(theta, q_reference).tolist()
        for first in range(0, len(order), START_IK_BATCH):
            if max_grasps is not None and found >= max_grasps:
                return
            ks = order[first:first + START_IK_BATCH]
            poll()
            batch: list[tuple[np.ndarray, int]] = []
            # A call's fixed cost is most of the IK's: one call per batch of grasps.
            for k, sols in zip(ks, self._ik_candidates([(theta, k) for k in ks], q_reference,
                                                       arrive_open=True)):
                poll()
                qs = self._kept(sols, theta, per_grasp, True)
                batch += [(q, int(k)) for q in qs]
                found += len(qs) > 0
                if max_grasps is not None and found >= max_grasps:
                    break
            batch.sort(key=lambda start: float(np.linalg.norm(start[0] - q_reference)))
            yield batch

    def successors(self, node: Node, theta_goal: float, sign: float,
                   rng: np.random.Generator) -> list[Node]:
        """The children of node toward theta_goal (turning by sign): theta steps with the
        current and neighbouring grasps, then in-place re-grasps (module docstring of
        :mod:`.planner`, 'Successors')."""
        cfg = self.cfg
        out = []
        remaining = abs(theta_goal - node.theta)
        neighbours = self.cs.neighbours(node.k)
        n_extra = min(cfg.grasp_candidates - 1, len(neighbours))
        scale = 1.0
        # Near a wrist singularity a full step needs more than max_joint_step_rad: halve the
        # step (down to min_theta_step_deg) until some child is found.
        while not out:
            steps = []  # (theta, k) in the order they are tried
            for _ in range(cfg.theta_samples):
                step = scale * math.radians(rng.uniform(cfg.theta_step_deg - cfg.theta_spread_deg,
                                                        cfg.theta_step_deg + cfg.theta_spread_deg))
                theta = theta_goal if step >= remaining else node.theta + sign * step
                ks = [node.k] + list(rng.choice(neighbours, size=n_extra, replace=False)
                                     if n_extra else [])
                steps += [(theta, int(k)) for k in ks]
            out += self.children(node, steps)
            scale *= 0.5
            if scale * cfg.max_step_deg < cfg.min_theta_step_deg:
                break
        # Re-grasp in place: slide/roll the hand to a neighbouring caging grasp with the
        # object still, which lets the arm walk away from a joint limit it is turning into.
        regrasps = rng.choice(neighbours, size=min(cfg.regrasp_candidates, len(neighbours)),
                              replace=False) if cfg.regrasp_candidates else []
        return out + self.children(node, [(node.theta, int(k)) for k in regrasps])

    def children(self, node: Node, steps: list[tuple[float, int]]) -> list[Node]:
        """For each (theta, grasp k) of ``steps``, in order, the child: the first of the
        nearest ``ik_solutions`` IK solutions for grasp k at theta within
        ``max_joint_step_rad`` of node whose motion from it is valid (none if no solution
        is); the IK of all of them in one batch (:meth:`_ik_candidates`)."""
        cfg = self.cfg
        out = []
        for (theta, k), sols in zip(steps, self._ik_candidates(steps, node.q,
                                                               max_solutions=cfg.ik_solutions)):
            for q in sols:
                if float(np.max(np.abs(q - node.q))) > cfg.max_joint_step_rad:
                    continue
                if self.motion_valid(node.q, node.theta, q, theta):
                    out.append(Node(q, theta, k, node.g + float(np.linalg.norm(q - node.q)),
                                    node))
                    break
        return out


class StartFeed:
    """The search's start nodes, made a batch of caging grasps at a time
    (:meth:`RotationSteps.start_batches`) when the search needs them.

    Every start has g = 0 at theta_i, so in A* all of them wait at the same f while the first
    one's subtree is searched; a new batch is made only when no start made so far is left on
    the open list and the search would next pop a node no better than a start. In the grid
    at d9a6347 the start search (up to ``start_grasps`` = 40 grasps x 3 solutions, each with
    the approach hand's finger sweep) took 46 % of the rotation's time, while the search
    rarely left the first few starts' subtrees.
    """

    def __init__(self, steps: RotationSteps, theta: float, q_reference: np.ndarray,
                 per_grasp: int, max_grasps: int | None, poll: Callable[[], None]) -> None:
        self._batches = steps.start_batches(theta, q_reference, per_grasp, poll, max_grasps)
        #: (q, k) of every start made so far, in the order made.
        self.starts: list[tuple[np.ndarray, int]] = []
        #: No caging grasp is left to make starts from.
        self.exhausted = False

    def more(self) -> list[tuple[np.ndarray, int]]:
        """The next non-empty batch of starts (also added to :attr:`starts`); [] when the
        grasps are exhausted."""
        for batch in self._batches:
            if batch:
                self.starts += batch
                return batch
        self.exhausted = True
        return []

    @property
    def configurations(self) -> np.ndarray:
        """(m, 7) q of :attr:`starts` [rad]."""
        return np.array([q for q, _ in self.starts]).reshape(-1, 7)


def densify(motion: RotationSteps, goal: Node) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                      np.ndarray]:
    """(path, thetas, grasp indices, node rows): the nodes and every point checked between
    them, so the output is exactly the polyline that was validated."""
    nodes = []
    while goal is not None:
        nodes.append(goal)
        goal = goal.parent
    nodes.reverse()
    Q, TH, K, W = [nodes[0].q], [nodes[0].theta], [nodes[0].k], [0]
    for a, b in zip(nodes[:-1], nodes[1:]):
        n = motion.segments(a.q, a.theta, b.q, b.theta)
        for i in range(1, n):
            Q.append(a.q + (i / n) * (b.q - a.q))
            TH.append(a.theta + (i / n) * (b.theta - a.theta))
            K.append(a.k)
        Q.append(b.q)  # nodes exactly, not re-interpolated
        TH.append(b.theta)
        K.append(b.k)
        W.append(len(Q) - 1)
    return np.array(Q), np.array(TH), np.array(K, dtype=int), np.array(W)
