# Fig. 3(d) of Chang, Srinivasa & Pollard (ICRA 2010): bring the watering can from the counter
# to the plant. Scene file format version 1; conventions as in kettle_counter.yaml (SI units,
# world z up, rpy fixed-axis X-Y-Z in rad unless the key ends in _deg).
#
# Layout: here HERB does not stand at the world origin. Its base is at (2.0, 0.9) facing world
# +y (yaw 90 deg), so in the robot's own frame: the counter is in front (front edge 0.45 m
# ahead, wall behind it), the plant on a stand to the right. Right shoulder in the world:
# (2.189, 0.979, 0.915). HERB stood 0.35 m from the counter until its body was modelled: its
# left hand, resting at relaxed_home, reaches 0.434 m ahead at knee height, inside a solid
# counter, so the base stands 0.10 m further back. The can is presented with its rear handle to the robot's left
# (theta_i = 190 deg world = 100 deg in the robot frame).
# How far in front of the robot the object stands is not hand-set: scripts/layout_scenes
# (pregrasp_planner/scene_layout.py) puts it at the nearest placement at which no direct
# grasp with the handle pointing straight away has a collision-free IK solution (issue 12).
version: 1
name: watering_can_plant
description: "Fig. 3(d): watering can from the kitchen counter to a potted plant on a stand."

robot:
  base_pose: {xyz: [2.0, 0.9, 0.0], rpy_deg: [0, 0, 90]}

furniture:
  # The floor, 6 x 6 m around the robot, top at z = 0: nothing may pass under the furniture
  # (a carried object once did, below a cabinet that stands on it).
  floor:       {size: [6.0, 6.0, 0.10], pose: {xyz: [2.0, 1.0, -0.05], rpy: [0, 0, 0]}}
  # Kitchen counter 0.91 m high, 0.64 m deep, 1.20 m run, solid; front edge at world y = 1.35.
  counter:      {size: [1.20, 0.64, 0.91], pose: {xyz: [1.85, 1.67, 0.455], rpy: [0, 0, 0]}}
  kitchen_wall: {size: [1.75, 0.03, 2.40], pose: {xyz: [2.125, 2.005, 1.20], rpy: [0, 0, 0]}}
  # Plant stand: 0.70 m high, 0.40 x 0.60 m top. Pot: 0.26 m (~10") across, 0.22 m high,
  # at the far end of the stand; foliage as a 0.32 x 0.32 x 0.35 m box above it.
  plant_stand:   {size: [0.40, 0.60, 0.70], pose: {xyz: [2.75, 1.35, 0.35], rpy: [0, 0, 0]}}
  plant_pot:     {size: [0.26, 0.26, 0.22], pose: {xyz: [2.75, 1.50, 0.81], rpy: [0, 0, 0]}}
  plant_foliage: {size: [0.32, 0.32, 0.35], pose: {xyz: [2.75, 1.50, 1.095], rpy: [0, 0, 0]}}

objects:
  watering_can:
    # 5 l plastic watering can: body 0.25 long x 0.15 wide x 0.25 high; vertical rear grip bar
    # 0.14 m long, 0.024 m thick, 0.033 m clear of the body; spout 0.30 m at 40 deg up with a
    # rose, reaching 0.37 m from the pivot (twice as far as the handle, 0.18 m).
    # 1.5 kg = 0.4 kg can + 1.1 l water.
    mass_kg: 1.5
    support: counter
    pivot_xy_world: [2.050, 1.550]   # scripts/layout_scenes: 0.65 m in front of herb_base, -0.050 m to its left
    theta_initial_deg: 190           # world yaw of +x (toward the handle): to the robot's left
    upright_tolerance_deg: 6         # paper, Sec. V-A
    handle: handle
    handle_axis: vertical
    geometry:   # object frame: body centre axis, z = 0 on the counter, +x toward the handle
      body:          {kind: box, size: [0.25, 0.15, 0.25], pose: {xyz: [0, 0, 0.125], rpy: [0, 0, 0]}}
      handle:        {kind: cylinder, radius: 0.012, length: 0.14, pose: {xyz: [0.17, 0, 0.14], rpy: [0, 0, 0]}}
      handle_top:    {kind: box, size: [0.06, 0.02, 0.015], pose: {xyz: [0.15, 0, 0.21], rpy: [0, 0, 0]}}
      handle_bottom: {kind: box, size: [0.06, 0.02, 0.015], pose: {xyz: [0.15, 0, 0.07], rpy: [0, 0, 0]}}
      spout:         {kind: cylinder, radius: 0.012, length: 0.30, pose: {xyz: [-0.215, 0, 0.156], rpy_deg: [0, -50, 0]}}
      rose:          {kind: sphere, radius: 0.03, pose: {xyz: [-0.34, 0, 0.26], rpy: [0, 0, 0]}}
    # Handle frame w: on the bar axis at its middle, x up along the bar, z toward the pivot
    # (approach from outside the handle). See kettle_counter.yaml.
    grasp_regions:
      power:
        T0_w: {xyz: [0.17, 0, 0.14], rpy_deg: [0, -90, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
        bounds: {xyz: [[-0.02, 0.02], [0, 0], [0, 0]], rpy_deg: [[-30, 30], [0, 0], [0, 0]]}
      power_flipped:
        T0_w: {xyz: [0.17, 0, 0.14], rpy_deg: [0, -90, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy_deg: [0, 0, 180]}
        bounds: {xyz: [[-0.02, 0.02], [0, 0], [0, 0]], rpy_deg: [[-30, 30], [0, 0], [0, 0]]}
    # No caging region: the planner generates caging grasps from the handle's geometry and the
    # hand's (pregrasp_planner/planners/rotation/caging_candidates.py).

destinations:
  plant:
    # Next to the pot on the free end of the stand, from resting on it up to 10 cm above it
    # (holding the can there to water), any yaw, upright.
    surface: plant_stand
    region:
      T0_w: {xyz: [2.75, 1.13, 0.70], rpy: [0, 0, 0]}
      Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
      bounds: {xyz: [[-0.05, 0.05], [-0.05, 0.05], [0.0, 0.10]], rpy_deg: [[0, 0], [0, 0], [-180, 180]]}

default_task: {object: watering_can, destination: plant}
