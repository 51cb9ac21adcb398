"""The viser scene and panel of one fetch: robot, world, planned paths, s(theta).

Scene nodes (world frame, metres):
  /robot            the URDF of /robot_description (ViserUrdf), at the joint states given
  /world            /scene_markers: furniture and objects, coloured by coupling
  /paths/<stage>    each stage's planned trajectory as the path of the grasp point
                    (bh_grasp); the transport's coloured by c(q) (colormap: dark blue = low
                    cost, orange = high)
  /paths/object     the rotation's object path: each primitive's arc, and the object at theta_t
Panel: the run, the stage, visibility checkboxes, the colour scale and the s(theta) plot.
The server binds to `host` (127.0.0.1 unless the caller says otherwise).
"""
from __future__ import annotations

import threading
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import viser
from viser.extras import ViserUrdf

from pregrasp_viewer import object_path
from pregrasp_viewer.colormap import cost_colors, cost_range
from pregrasp_viewer.markers_draw import MarkerLayer
from pregrasp_viewer.payload_path import BASE_LINK, path_costs
from pregrasp_viewer.robot_model import HAND_LINK, RobotModel

__all__ = ["FetchView", "STAGE_COLORS"]

#: RGB of each stage's hand path (the transport's is coloured by cost instead).
STAGE_COLORS = {"approach": (40, 110, 230), "rotation": (0, 170, 200),
                "reach": (170, 60, 200), "transport": (0, 0, 0)}
OBJECT_PATH_COLOR = (0, 170, 200)
PATH_THICKNESS_M = 0.008


def _trajectory(result: Any) -> tuple[tuple[str, ...], np.ndarray]:
    """(joint names, (K, J) positions [rad]) of a StageResult's trajectory."""
    traj = result.trajectory
    return tuple(traj.joint_names), np.array([list(p.positions) for p in traj.points], float)


def _segments(points: np.ndarray) -> np.ndarray:
    """(K-1, 2, 3) consecutive pairs of a (K, 3) polyline."""
    return np.stack([points[:-1], points[1:]], axis=1)


class FetchView:
    """One viser server showing one fetch (thread-safe: calls are serialized).

    `port` 0 lets the OS choose a free one (read it back from `.port`); viser moves on to
    the next port when the one asked for is taken, so `.port` is the one to connect to."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, title: str = "fetch") -> None:
        self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        self.title = title   # also what the page's connection status shows (browser.py)
        self.server.scene.set_up_direction("+z")
        self._lock = threading.RLock()
        self.robot: RobotModel | None = None
        self._urdf_view: ViserUrdf | None = None
        self._joints: dict[str, float] = {}
        self._world = MarkerLayer(self.server, "/world")
        self.markers: Any | None = None
        self.objects: Any | None = None
        self._first_markers: Any | None = None
        self._first_objects: Any | None = None
        self._drawn_results: tuple[int, ...] | None = None
        self._path_nodes: list[Any] = []
        self.transport_costs: np.ndarray | None = None
        gui = self.server.gui
        self.title_md = gui.add_markdown(f"**{title}**")
        self.status_md = gui.add_markdown("waiting for /robot_description")
        self.show_robot = gui.add_checkbox("Robot", True)
        self.show_world = gui.add_checkbox("World", True)
        self.show_paths = gui.add_checkbox("Planned paths", True)
        self.show_robot.on_update(lambda _: self._set_visible("/robot", self.show_robot.value))
        self.show_world.on_update(lambda _: self._set_visible("/world", self.show_world.value))
        self.show_paths.on_update(lambda _: self._set_visible("/paths", self.show_paths.value))
        self.legend_md = gui.add_markdown(self._legend(None))
        self.plot_md = gui.add_markdown("s(θ): waiting for the selection")
        self.plot_image: Any | None = None
        self._roots = {name: self.server.scene.add_frame(name, show_axes=False)
                       for name in ("/robot", "/world", "/paths")}

    # --- state in ----------------------------------------------------------------------
    def set_robot(self, urdf_xml: str) -> None:
        """Draw the robot of a URDF (again if it changed)."""
        with self._lock:
            if self.robot is not None and self.robot.urdf_xml == urdf_xml:
                return
            if self._urdf_view is not None:
                self._urdf_view.remove()
            self.robot = RobotModel(urdf_xml)
            self._urdf_view = ViserUrdf(self.server, self.robot.urdf, root_node_name="/robot")
            if self._joints:
                self.set_joints(self._joints)
            self.status_md.content = "robot loaded"

    def set_joints(self, positions: Mapping[str, float]) -> None:
        """Put the robot at joint positions (name -> rad); others keep their last value."""
        with self._lock:
            self._joints.update(positions)
            if self._urdf_view is not None and self.robot is not None:
                self._urdf_view.update_cfg(self.robot.configuration(self._joints))

    def set_markers(self, markers: Any | None) -> None:
        """Draw a /scene_markers MarkerArray (None: clear)."""
        with self._lock:
            if markers is not None and self._first_markers is None:
                self._first_markers = markers
            self.markers = markers
            self._world.show(markers)

    def set_objects(self, states: Any) -> None:
        """Remember the latest /objects ObjectStates (the rotation path starts from them)."""
        with self._lock:
            if self._first_objects is None:
                self._first_objects = states
            self.objects = states

    def reset_paths(self, objects: Any | None, markers: Any | None) -> None:
        """A new fetch: forget the drawn paths; its rotation path starts from `objects` and
        `markers` (the world when the goal came)."""
        with self._lock:
            self._first_objects, self._first_markers = objects, markers
            self._drawn_results = None
            self.set_stage_results([])

    def set_status(self, text: str) -> None:
        """The panel's status line (markdown)."""
        self.status_md.content = text

    def set_scores_image(self, image: np.ndarray, caption: str) -> None:
        """Show the s(theta) plot (RGB uint8) with a caption (markdown)."""
        with self._lock:
            self.plot_md.content = caption
            if self.plot_image is None:
                self.plot_image = self.server.gui.add_image(image, format="png")
            else:
                self.plot_image.image = image

    def set_stage_results(self, results: Sequence[Any],
                          object_name: str | None = None) -> None:
        """Draw the planned paths of the StageResults `results` (the ones published so far;
        redrawn only when they change)."""
        with self._lock:
            key = tuple(id(r) for r in results)
            if key == self._drawn_results or self.robot is None:
                return
            self._drawn_results = key
            for node in self._path_nodes:
                node.remove()
            self._path_nodes = []
            self.transport_costs = None
            for i, result in enumerate(results):
                if len(result.trajectory.points) < 2 or result.stage not in STAGE_COLORS:
                    continue
                self._draw_stage(i, result)
                if result.stage == "rotation" and len(result.object_theta_rad) and object_name:
                    self._draw_object_path(result, object_name)
            self.legend_md.content = self._legend(self.transport_costs)

    # --- drawing -----------------------------------------------------------------------
    def _draw_stage(self, index: int, result: Any) -> None:
        assert self.robot is not None
        names, Q = _trajectory(result)
        points = self.robot.link_path(HAND_LINK, names, Q, base=self._joints)
        segments = _segments(points)
        if result.stage == "transport":
            q0 = self.robot.configuration(self._joints)
            T_base = self.robot.link_poses(q0)[BASE_LINK]
            costs = path_costs(T_base, names, Q)
            self.transport_costs = costs
            rgb = cost_colors(costs)
            colors = np.stack([rgb[:-1], rgb[1:]], axis=1)
        else:
            colors = STAGE_COLORS[result.stage]
        self._path_nodes.append(self.server.scene.add_line_segments(
            f"/paths/{index}_{result.stage}", segments, colors,
            thickness=PATH_THICKNESS_M * (1.8 if result.stage == "transport" else 1.0)))

    def _draw_object_path(self, result: Any, object_name: str) -> None:
        markers, states = self._first_markers, self._first_objects
        if markers is None or states is None:
            return
        state = next((s for s in states.objects if s.name == object_name), None)
        prims = object_path.object_marker_poses(markers, object_name)
        if state is None or not prims:
            return
        p = state.pose.position
        pivot = np.array([p.x, p.y, p.z])
        thetas = np.asarray(result.object_theta_rad, float)
        arcs = object_path.arcs([T for _, T in prims], pivot, state.theta_rad, thetas)
        for i, arc in enumerate(arcs):
            self._path_nodes.append(self.server.scene.add_line_segments(
                f"/paths/object/arc_{i}", _segments(arc), OBJECT_PATH_COLOR,
                thickness=0.004))
        for i, (m, T) in enumerate(prims):   # the object where the rotation leaves it
            T_end = object_path.turned(T, pivot, thetas[-1] - state.theta_rad)
            ghost = _GhostMarker(m, T_end)
            self._path_nodes.append(self._ghost(f"/paths/object/end_{i}", ghost))

    def _ghost(self, name: str, g: "_GhostMarker") -> Any:
        from scipy.spatial.transform import Rotation
        x, y, z, w = Rotation.from_matrix(g.T[:3, :3]).as_quat()
        kw = dict(color=OBJECT_PATH_COLOR, opacity=0.35, wxyz=(w, x, y, z), position=g.T[:3, 3])
        s, scene = g.marker.scale, self.server.scene
        if g.marker.type == 1:
            return scene.add_box(name, dimensions=(s.x, s.y, s.z), **kw)
        if g.marker.type == 2:
            return scene.add_icosphere(name, radius=0.5 * s.x, **kw)
        return scene.add_cylinder(name, radius=0.5 * s.x, height=s.z, **kw)

    def _set_visible(self, name: str, visible: bool) -> None:
        self._roots[name].visible = visible

    @staticmethod
    def _legend(costs: np.ndarray | None) -> str:
        parts = [f"<span style='color:rgb{c}'>■</span> {s}" for s, c in STAGE_COLORS.items()
                 if s != "transport"]
        text = ("Paths of the grasp point: " + ", ".join(parts)
                + "; the object's path and where the rotation leaves it (cyan, thin)")
        if costs is not None:
            lo, hi = cost_range(costs)
            text += (f"<br/>transport coloured by c(q): {lo:.4f} 1/N (dark blue) to "
                     f"{hi:.4f} 1/N (orange)")
        return text

    def robot_base(self) -> np.ndarray | None:
        """(3,) world position of herb_base in the URDF [m] (None before the URDF)."""
        with self._lock:
            if self.robot is None:
                return None
            q0 = self.robot.configuration(self._joints)
            return self.robot.link_poses(q0)[BASE_LINK][:3, 3]

    # --- camera ------------------------------------------------------------------------
    def aim_camera(self, look_at: np.ndarray, position: np.ndarray, fov_rad: float = 0.9) -> None:
        """The initial camera of every browser that connects (and of those connected)."""
        cam = self.server.initial_camera
        cam.look_at, cam.position, cam.up, cam.fov = (tuple(map(float, look_at)),
                                                      tuple(map(float, position)),
                                                      (0.0, 0.0, 1.0), float(fov_rad))
        for client in self.server.get_clients().values():
            client.camera.look_at, client.camera.position = look_at, position

    def on_client(self, callback: Callable[[Any], None]) -> None:
        """Call `callback(client)` for every browser that connects."""
        self.server.on_client_connect(callback)

    @property
    def port(self) -> int:
        """The TCP port the server is bound to."""
        return int(self.server.get_port())

    def stop(self) -> None:
        """Stop the web server."""
        self.server.stop()


class _GhostMarker:
    """A marker's shape at another pose (4x4 world)."""

    def __init__(self, marker: Any, T: np.ndarray) -> None:
        self.marker, self.T = marker, T
