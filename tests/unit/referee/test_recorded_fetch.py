"""The recording referee's checks on synthetic data: each one finds what it is for."""
from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np

from pregrasp_referee.recorded_fetch import (RecordedFetch, _rotation_end, _speed_violations,
                                             _velocity_limits)

URDF = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <limit lower="-1" upper="1" effort="1" velocity="2.0"/></joint>
  <joint name="fixed" type="fixed"><parent link="b"/><child link="c"/></joint>
</robot>"""


def test_velocity_limits_come_from_the_moving_joints_of_the_urdf() -> None:
    assert _velocity_limits(URDF) == {"j1": 2.0}


def test_a_joint_faster_than_its_limit_is_reported_and_one_at_it_is_not() -> None:
    t = np.array([0.0, 0.02, 0.04])
    at_limit = np.array([[0.0], [0.04], [0.08]])          # 2 rad/s
    assert _speed_violations("x", ("j1",), at_limit, t, {"j1": 2.0}) == []
    over = np.array([[0.0], [0.04], [0.0801]])            # 2.005 rad/s on the second step
    (msg,) = _speed_violations("x", ("j1",), over, t, {"j1": 2.0})
    assert "j1 moves at 2.005000 rad/s" in msg


def _fetch_with_yaws(yaws_and_couplings: list[tuple[float, str]]) -> RecordedFetch:
    states = [(k, NS(objects=[NS(name="kettle", theta_rad=yaw, coupling=c)]))
              for k, (yaw, c) in enumerate(yaws_and_couplings)]
    return RecordedFetch({}, np.zeros(0, dtype=np.int64), (), np.zeros((0, 0)), [], [], states,
                         ["furniture/table"])


def test_the_rotation_end_is_the_yaw_where_the_cage_lets_go() -> None:
    theta_t = math.radians(110.0)
    ok = _fetch_with_yaws([(0.3, "free"), (1.0, "caged"), (theta_t, "caged"),
                           (theta_t + 2 * math.pi, "free"), (5.0, "fixtured")])
    assert _rotation_end(ok, "kettle", theta_t) == []
    short = _fetch_with_yaws([(1.0, "caged"), (theta_t - 0.0216, "free")])
    (msg,) = _rotation_end(short, "kettle", theta_t)
    assert "1.2376 deg from theta_t" in msg
    assert "never caged" in _rotation_end(_fetch_with_yaws([(1.0, "free")]), "kettle", 0.0)[0]
