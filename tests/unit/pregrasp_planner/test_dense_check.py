"""Dense segment checks refined near furniture (and HERB's body): the refinement finds thin
bands a fixed step misses, only where the robot is near; the near test agrees with exact
distances."""
from __future__ import annotations

import fcl
import numpy as np
import pytest

from pregrasp_planner.collision.checker import NEAR_FURNITURE_M, SELF_QUERIES, CollisionChecker
from pregrasp_planner.collision.dense_check import segment_clear, segment_samples
from wam_description.models import load_wam
from wam_description.scene import load_scene


class _Band:
    """A 1-D 'segment' s in [0, 1] invalid on [lo, hi]; 'near' within `margin` of the band."""

    def __init__(self, lo: float, hi: float, margin: float) -> None:
        self.lo, self.hi, self.margin = lo, hi, margin
        self.s = 0.0
        self.calls = 0

    def valid_at(self, s: float) -> bool:
        self.s, self.calls = s, self.calls + 1
        return not (self.lo <= s <= self.hi)

    def near_now(self) -> bool:
        return self.lo - self.margin <= self.s <= self.hi + self.margin


def test_segment_samples() -> None:
    assert segment_samples(0.0, 0.1) == 1
    assert segment_samples(0.3, 0.1) == 3  # exactly 3 steps despite rounding
    assert segment_samples(0.31, 0.1) == 4


def test_a_band_between_samples_is_found_only_by_the_refinement() -> None:
    n, refine = 10, 4  # coarse samples every 0.1, refined every 0.025
    band = _Band(0.51, 0.54, margin=0.1)  # misses 0.5 and 0.6, wider than 0.025
    assert segment_clear(band.valid_at, band.near_now, n, refine) is False
    far = _Band(0.51, 0.54, margin=-1.0)  # never "near": only the fixed samples run
    assert segment_clear(far.valid_at, far.near_now, n, refine) is True
    assert far.calls == n + 1


@pytest.mark.parametrize("lo", np.linspace(0.0, 0.97, 41))
def test_every_band_wider_than_the_fine_step_is_found(lo: float) -> None:
    n, refine = 10, 4
    band = _Band(lo, lo + 1.0 / (n * refine) + 1e-9, margin=0.1)
    assert segment_clear(band.valid_at, band.near_now, n, refine) is False


def test_only_intervals_next_to_near_samples_are_refined() -> None:
    n, refine = 10, 4
    band = _Band(2.0, 2.0, margin=0.0)  # no invalid s in [0, 1]
    band.near_now = lambda: abs(band.s - 0.3) < 1e-9  # only the sample at 0.3 is near
    assert segment_clear(band.valid_at, band.near_now, n, refine) is True
    # 11 coarse samples + 3 inside each of [0.2, 0.3] and [0.3, 0.4]
    assert band.calls == n + 1 + 2 * (refine - 1)


def _furniture_distance(checker: CollisionChecker, q: np.ndarray) -> float:
    """Smallest distance [m] from the arm to what near_obstacle watches without a held
    object: the furniture, and HERB's body (from the links the body is checked against)."""
    furniture = checker.clearance(q, ignore_objects=tuple(checker.scene.objects))  # places q
    groups = {a for a, others in SELF_QUERIES if "body" in others}
    arm = fcl.DynamicAABBTreeCollisionManager()
    arm.registerObjects([o for g in groups for o in checker.fcl._groups[g].objects])
    arm.setup()
    data = fcl.DistanceData()
    checker.fcl._groups["body"].manager.distance(arm, data, fcl.defaultDistanceCallback)
    return min(furniture, data.result.min_distance)


def _crossing(f, a: float, b: float, target: float) -> float:
    """t in [a, b] with f(t) ~= target, by bisection (f(a) < target < f(b))."""
    for _ in range(40):
        m = 0.5 * (a + b)
        a, b = (m, b) if f(m) < target else (a, m)
    return 0.5 * (a + b)


def test_near_furniture_agrees_with_the_exact_distance() -> None:
    scene = load_scene("skillet_counter")
    checker = CollisionChecker(load_wam(scene.robot_base_pose), scene)
    wam, rng = checker.wam, np.random.default_rng(3)
    checked = 0
    for _ in range(5000):
        if checked == 6:
            break
        q_hit = rng.uniform(wam.q_lower, wam.q_upper)
        if not checker.is_valid(q_hit, ignore_objects=tuple(scene.objects), check_self=False) \
                and _furniture_distance(checker, q_hit) <= 0.0:
            line = lambda t: q_hit + t * (wam.q_home - q_hit)  # noqa: E731 - home is far away
            dist = lambda t: _furniture_distance(checker, line(t))  # noqa: E731
            if dist(1.0) < 0.02:
                continue
            for d, expect_near in ((0.4 * NEAR_FURNITURE_M, True),
                                   # grown boxes are square at the corners: up to sqrt(3) x
                                   (2.0 * NEAR_FURNITURE_M, False)):
                q = line(_crossing(dist, 0.0, 1.0, d))
                assert abs(_furniture_distance(checker, q) - d) < 1e-4
                checker.is_valid(q)  # places the arm
                assert checker.near_obstacle() is expect_near, (d, q)
            checked += 1
    assert checked == 6  # configurations touching furniture were found and tested


def test_a_held_object_near_furniture_counts_as_near() -> None:
    """A cube in the hand, face to face with the counter at a known gap, the arm at home (far
    from everything): near within NEAR_FURNITURE_M only when the check holds the cube."""
    import fcl
    import pinocchio as pin

    from pregrasp_planner.collision.checker import HeldObject

    scene = load_scene("kettle_counter")
    checker = CollisionChecker(load_wam(scene.robot_base_pose), scene)
    q = checker.wam.q_home
    data = checker.model.createData()
    pin.framesForwardKinematics(checker.model, data, q)
    T_world_grasp = data.oMf[checker.model.getFrameId("bh_grasp")].homogeneous
    counter = scene.box("counter")
    side = 0.05
    for gap_m, expect_near in ((0.4 * NEAR_FURNITURE_M, True), (2.0 * NEAR_FURNITURE_M, False)):
        T_world_cube = np.array(counter.T_world_box, dtype=float)
        # beside the counter's +y face (toward the table; the wall is behind its -y face), at
        # mid height; the counter's frame is axis-aligned with the world
        T_world_cube[1, 3] += counter.size_xyz_m[1] / 2 + side / 2 + gap_m
        cube = HeldObject("kettle", (("box", (side, side, side), np.eye(4)),),
                          np.linalg.inv(T_world_grasp) @ T_world_cube,
                          support_top_z_m=scene.box(scene.objects["kettle"].support).top_z)
        # the independent distance: python-fcl, cube to every furniture box
        probe = fcl.CollisionObject(fcl.Box(side, side, side),
                                    fcl.Transform(T_world_cube[:3, :3], T_world_cube[:3, 3]))
        gaps = [fcl.distance(probe, fcl.CollisionObject(
            fcl.Box(*b.size_xyz_m), fcl.Transform(b.T_world_box[:3, :3], b.T_world_box[:3, 3])),
            fcl.DistanceRequest(), fcl.DistanceResult()) for b in scene.furniture]
        assert min(gaps) == pytest.approx(gap_m, abs=1e-6)
        assert checker.is_valid(q, held=cube)
        assert checker.near_obstacle() is expect_near, gap_m
        assert checker.is_valid(q)  # the same arm without the cube is far from everything
        assert checker.near_obstacle() is False
