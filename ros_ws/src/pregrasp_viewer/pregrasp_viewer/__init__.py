"""A 3D view of a fetch in the browser, drawn with viser (three.js; URDF through yourdfpy).

* `recording`   - an MCAP recording read into arrays and message lists (mcap_ros2; no rclpy)
* `timeline`    - what the world looked like at a time of a recording (binary search)
* `robot_model` - the URDF from /robot_description: joint order and link poses (yourdfpy)
* `payload_path`- the payload cost c(q) of a path's configurations (the planner's Eqs. 1-3)
* `colormap`    - c(q) -> RGB
* `scene_match` - which packaged scene a recording's furniture markers are
* `selection_scores` - s(theta) of the selection, as recorded (or recomputed from the scene)
* `polar_plot`  - s(theta) as a polar plot image (matplotlib, Agg)
* `markers_draw`- visualization_msgs markers as viser primitives
* `fetch_view`  - the viser scene and panel: robot, world, planned paths, the plot
* `replay`      - a recording on a timeline (slider, play button)
* `live`        - the running graph (the only module importing rclpy)
* `browser`     - headless Chromium (playwright) screenshots of a view

Every pose is in the world frame (the URDF's root link `world`, the frame of /objects and
/scene_markers), in metres; angles in radians unless a name says deg.
"""
