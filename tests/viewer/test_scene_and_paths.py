"""The scene found from a recording's markers, the rotation's object path, the markers and
the robot as drawn in viser (the scene graph the browser receives; no browser here)."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import synthetic_recording as sr
from pregrasp_viewer import object_path
from pregrasp_viewer.fetch_view import FetchView
from pregrasp_viewer.markers_draw import MarkerLayer
from pregrasp_viewer.recording import read_recording
from pregrasp_viewer.replay import Replay
from pregrasp_viewer.scene_match import match_scene, packaged_scenes
from wam_description.scene import load_scene
from wam_sim.markers import scene_markers


def _markers(scene_name: str):
    from builtin_interfaces.msg import Time
    scene = load_scene(scene_name)
    poses = {n: (o.T_world_object(o.theta_initial_rad), "free") for n, o in scene.objects.items()}
    return scene_markers(scene, poses, Time())


def test_the_packaged_scenes_are_told_apart_by_their_markers() -> None:
    names = packaged_scenes()
    assert set(names) == {"kettle_counter", "skillet_cabinet", "skillet_counter",
                          "watering_can_plant"}
    for name in names:
        assert match_scene(_markers(name)) == name


def test_furniture_moved_by_a_centimetre_matches_no_scene() -> None:
    markers = _markers("skillet_cabinet")
    box = next(m for m in markers.markers if m.ns.startswith("furniture/"))
    box.pose.position.x += 0.01
    assert match_scene(markers) is None


def test_the_object_path_turns_about_the_pivot_through_the_object_frame() -> None:
    scene = load_scene("kettle_counter")
    kettle = scene.objects["kettle"]
    theta0, theta1 = 0.3, 1.9
    markers = _markers("kettle_counter")
    for m in markers.markers:   # the kettle drawn at theta0 instead of its initial yaw
        if m.ns.startswith("object/kettle/"):
            prim = next(p for p in kettle.geometry if m.ns.endswith("/" + p.name))
            T = kettle.T_world_object(theta0) @ prim.T_object_prim
            m.pose.position.x, m.pose.position.y, m.pose.position.z = T[:3, 3]
            x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
            m.pose.orientation.x, m.pose.orientation.y = x, y
            m.pose.orientation.z, m.pose.orientation.w = z, w
    prims = object_path.object_marker_poses(markers, "kettle")
    assert prims
    pivot = kettle.T_world_object(theta0)[:3, 3]
    thetas = np.linspace(theta0, theta1, 9)
    arcs = object_path.arcs([T for _, T in prims], pivot, theta0, thetas)
    for (m, _), arc in zip(prims, arcs):
        prim = next(p for p in kettle.geometry if m.ns.endswith("/" + p.name))
        for theta, point in zip(thetas, arc):   # the scene model's own pose at each yaw
            expected = (kettle.T_world_object(theta) @ prim.T_object_prim)[:3, 3]
            np.testing.assert_allclose(point, expected, atol=1e-9)


def test_a_marker_layer_moves_adds_and_deletes_nodes() -> None:
    from visualization_msgs.msg import Marker, MarkerArray
    view = FetchView(port=0, title="markers")
    try:
        layer = MarkerLayer(view.server, "/test")
        layer.show(_markers("kettle_counter"))
        first = layer.node_names()
        assert "/test/furniture/counter/0" in first
        assert any(n.startswith("/test/object/kettle/") for n in first)
        only = Marker(ns="furniture/counter", id=0, type=Marker.CUBE, action=Marker.ADD)
        only.scale.x = only.scale.y = only.scale.z = 1.0
        only.pose.orientation.w = 1.0
        layer.show(MarkerArray(markers=[Marker(action=Marker.DELETEALL), only]))
        assert layer.node_names() == ["/test/furniture/counter/0"]
        layer.show(None)
        assert layer.node_names() == []
    finally:
        view.stop()


def _drawn_link_pose(view: FetchView, link: str) -> np.ndarray:
    """A link's world pose composed from the viser frames ViserUrdf sends to the browser
    (each frame's pose is relative to its parent node: '/robot/visual/a/b/link')."""
    frames = {h.name: h for h in view._urdf_view._joint_frames}   # noqa: SLF001 (test)
    name = next(n for n in frames if n.endswith("/" + link))
    T = np.eye(4)
    parts = name.split("/")
    for k in range(len(parts)):
        node = frames.get("/".join(parts[:k + 1]))
        if node is None:
            continue
        step = np.eye(4)
        w, x, y, z = node.wxyz
        step[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
        step[:3, 3] = node.position
        T = T @ step
    return T


def test_the_drawn_robot_follows_the_timeline_as_forward_kinematics(synthetic_mcap: Path) -> None:
    rec = read_recording(synthetic_mcap)
    model = pin.buildModelFromXML(rec.urdf_xml)
    data = model.createData()
    view = FetchView(port=0, title="fk")
    try:
        replay = Replay(view, rec)
        for t in (0.0, 1.5, 2.0):
            replay.slider.value = t        # as the browser's slider does: on_update shows t
            q = pin.neutral(model)
            for name, value in zip(sr.ARM, sr.joint_q(t)):
                q[model.joints[model.getJointId(name)].idx_q] = value
            pin.framesForwardKinematics(model, data, q)
            for link in ("wam_link2", "wam_link4", "wam_link7", "bh_palm", "bh_finger1_tip"):
                expected = data.oMf[model.getFrameId(link)].homogeneous
                np.testing.assert_allclose(_drawn_link_pose(view, link), expected,
                                           atol=1e-6, err_msg=f"{link} at t={t}")
        # Every stage with a trajectory is drawn, the transport with its costs.
        names = sorted(h.name for h in view._path_nodes)          # noqa: SLF001 (test)
        assert "/paths/1_rotation" in names and "/paths/2_transport" in names
        assert any(n.startswith("/paths/object/arc_") for n in names)
        assert view.transport_costs is not None and len(view.transport_costs) == 21
    finally:
        view.stop()


def test_the_selection_plot_is_recomputed_on_the_matched_scene(synthetic_mcap: Path) -> None:
    view = FetchView(port=0, title="scores")
    try:
        replay = Replay(view, read_recording(synthetic_mcap))
        replay.start_scores(wait=True)
        assert view.plot_image is not None
        image = view.plot_image.image
        assert image.ndim == 3 and image.shape[2] == 3
        assert "kettle_counter" in view.plot_md.content
        # The synthetic recording's theta_t (110 deg) is the one the default selection picks
        # for the kettle presented at 60 deg on kettle_counter, as in a real fetch.
        assert "the recorded θt" in view.plot_md.content, view.plot_md.content
    finally:
        view.stop()


def test_the_selection_plot_shows_the_recorded_scores() -> None:
    """A selection StageResult with candidates is plotted as recorded: nothing recomputed
    (no markers are given, so a recomputation could not even find the scene)."""
    from pregrasp_msgs.msg import StageResult, TransitionCandidate

    from pregrasp_viewer.scores_panel import show_scores
    from pregrasp_viewer.selection_scores import recorded_scores

    thetas = np.radians(np.arange(-180.0, 180.0, 30.0))
    scores = 1e-3 * (2.0 + np.cos(thetas - sr.THETA_T))   # a made-up smooth s(theta)
    candidates = [TransitionCandidate(theta_rad=float(t), num_configurations=n, score=float(s))
                  for t, s, n in zip(thetas, scores, range(1, len(thetas) + 1))]
    selection = StageResult(run_id="recorded", stage="selection", candidates=candidates,
                            theta_rad=float(thetas[np.argmin(scores)]))
    got = recorded_scores(selection, "kettle", sr.THETA_I)
    assert got is not None and got.scene == ""
    assert np.array_equal(got.theta_rad, thetas) and np.array_equal(got.score, scores)
    assert list(got.num_configurations) == list(range(1, len(thetas) + 1))
    assert got.agrees_with(selection.theta_rad)
    assert recorded_scores(StageResult(stage="selection"), "kettle", sr.THETA_I) is None
    view = FetchView(port=0, title="recorded scores")
    try:
        show_scores(view, None, "kettle", sr.THETA_I, "", selection, wait=True)
        assert view.plot_image is not None
        assert "as the fetch's selection recorded it" in view.plot_md.content
    finally:
        view.stop()
