"""The view in a real browser: Debian's headless Chromium (playwright) loads the page, the
robot is drawn where the browser's camera sees it, and moving the timeline moves it.

The robot's pixels are the pixels that change when the panel's "Robot" checkbox is clicked
off (the robot, and its shadow), left of the panel (which floats over the canvas). Its
screen region is independent of the rendering: the bounding sphere of every visual shape of
the recorded URDF (pinocchio's visual geometry model, coal's AABB radius) at the recorded
joints, projected with the camera the browser reports to the server (position, orientation,
vertical field of view, image size; OpenCV axes: x right, y down, z forward), grown by
REGION_MARGIN_PX.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import synthetic_recording as sr
from pregrasp_viewer.browser import ViewBrowser, require_chromium
from pregrasp_viewer.fetch_view import FetchView
from pregrasp_viewer.recording import read_recording
from pregrasp_viewer.replay import Replay

WIDTH, HEIGHT = 1280, 720
REGION_MARGIN_PX = 8
MIN_ROBOT_PIXELS = 3000      # the robot covers tens of thousands of pixels at this camera
MIN_INSIDE_FRACTION = 0.95   # the changed pixels outside the region: its shadow only
MIN_MOVED_PIXELS = 3000      # pixels the robot covers at one of two times only


def _shape_spheres(urdf: str, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centres (S, 3) [m], radii (S,) [m]) of the URDF's visual shapes at `q_arm`."""
    model = pin.buildModelFromXML(urdf)
    geoms = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    data, gdata = model.createData(), geoms.createData()
    q = pin.neutral(model)
    for name, value in zip(sr.ARM, q_arm):
        q[model.joints[model.getJointId(name)].idx_q] = value
    pin.updateGeometryPlacements(model, data, geoms, gdata, q)
    centres, radii = [], []
    for obj, placement in zip(geoms.geometryObjects, gdata.oMg):
        obj.geometry.computeLocalAABB()
        centres.append(placement.act(np.asarray(obj.geometry.aabb_center)))
        radii.append(obj.geometry.aabb_radius)
    return np.array(centres), np.array(radii)


def _region(camera, spheres: tuple[np.ndarray, np.ndarray], width: int,
            height: int) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) pixel box of the projected spheres, with the margin."""
    centres, radii = spheres
    w, x, y, z = camera.wxyz
    R = Rotation.from_quat([x, y, z, w]).as_matrix()          # camera -> world
    p_cam = (centres - camera.position) @ R                    # world -> camera
    assert (p_cam[:, 2] > radii).all(), "the robot is not in front of the camera"
    f = 0.5 * height / np.tan(0.5 * camera.fov)
    u = width / 2 + f * p_cam[:, 0] / p_cam[:, 2]
    v = height / 2 + f * p_cam[:, 1] / p_cam[:, 2]
    r = f * radii / p_cam[:, 2]    # a sphere's image is within this of its centre's (near)
    m = REGION_MARGIN_PX
    return (int(max((u - r).min() - m, 0)), int(max((v - r).min() - m, 0)),
            int(min((u + r).max() + m, width)), int(min((v + r).max() + m, height)))


def _inside(mask: np.ndarray, box: tuple[int, int, int, int]) -> int:
    x0, y0, x1, y1 = box
    return int(mask[y0:y1, x0:x1].sum())


def test_chromium_draws_the_robot_and_the_timeline_moves_it(synthetic_mcap: Path) -> None:
    require_chromium()    # a clear failure (run scripts/setup), never a skip
    rec = read_recording(synthetic_mcap)
    view = FetchView(port=0, title="browser test")
    try:
        replay = Replay(view, rec)
        with ViewBrowser(f"http://127.0.0.1:{view.port}/", WIDTH, HEIGHT,
                         status_text=view.title) as browser:
            assert "WebGL support: true" in browser.webgl_renderer(), browser.console[-10:]
            at_start = browser.settled()   # (viser's software-WebGL toast: top left, clear)
            (client,) = view.server.get_clients().values()
            camera = client.camera
            assert (camera.image_width, camera.image_height) == (WIDTH, HEIGHT)
            region_a = _region(camera, _shape_spheres(rec.urdf_xml, sr.Q_A), WIDTH, HEIGHT)

            label = browser.page.get_by_text("Robot", exact=True)
            panel_x = int(label.bounding_box()["x"]) - 16     # the panel's left edge, about
            assert region_a[2] <= panel_x, f"the robot {region_a} is under the panel"
            label.click()                                              # robot off
            no_robot = browser.settled()
            assert view.show_robot.value is False
            robot = np.any(at_start != no_robot, axis=2)
            robot[:, panel_x:] = False                                 # the checkbox itself
            inside = _inside(robot, region_a)
            print(f"robot pixels: {int(robot.sum())}, in its region {region_a}: {inside}")
            assert inside >= MIN_ROBOT_PIXELS
            assert inside >= MIN_INSIDE_FRACTION * robot.sum()

            label.click()                                              # robot on again
            browser.settled()
            slider = browser.page.get_by_role("slider").first
            slider.focus()
            browser.page.keyboard.press("End")                         # the timeline's end
            at_end = browser.settled()
            assert replay.slider.value == pytest.approx(replay.slider.max)
            label.click()                                              # robot off at the end
            no_robot_end = browser.settled()
            robot_end = np.any(at_end != no_robot_end, axis=2)
            robot_end[:, panel_x:] = False
            region_b = _region(camera, _shape_spheres(rec.urdf_xml, sr.Q_B), WIDTH, HEIGHT)
            inside_b = _inside(robot_end, region_b)
            moved = int((robot ^ robot_end).sum())
            print(f"robot pixels at the end: {int(robot_end.sum())}, in its region "
                  f"{region_b}: {inside_b}; pixels robot at one time only: {moved}")
            assert inside_b >= MIN_ROBOT_PIXELS
            assert inside_b >= MIN_INSIDE_FRACTION * robot_end.sum()
            assert region_a != region_b                 # FK: the arm's box moved on screen
            assert moved >= MIN_MOVED_PIXELS            # and the drawn robot with it
    finally:
        view.stop()
