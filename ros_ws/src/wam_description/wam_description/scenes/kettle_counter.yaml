# Fig. 3(c) of Chang, Srinivasa & Pollard (ICRA 2010): move the kettle from the table to the
# counter. Scene file format version 1 (loader: wam_description/scene/loader.py).
#
# Conventions: SI units (m, rad, kg); world z up; a pose is {xyz: [x, y, z], rpy: [r, p, y]}
# with fixed-axis X-Y-Z roll-pitch-yaw, R = Rz(y) Ry(p) Rx(r). Any angle key may instead end in
# `_deg` to be given in degrees (exactly one of the two spellings).
#
# Layout (world = herb_base here): HERB faces +x; its right shoulder (J1/J2) is at
# (0.079, -0.189, 0.915). The dining table is in front, the kitchen counter on the right.
# The kettle is presented with its handle turned away to the left (theta_i = 60 deg).
# How far in front of the robot the object stands is not hand-set: scripts/layout_scenes
# (pregrasp_planner/scene_layout.py) puts it at the nearest placement at which no direct
# grasp with the handle pointing straight away has a collision-free IK solution (issue 12).
version: 1
name: kettle_counter
description: "Fig. 3(c): kettle from the dining table to the kitchen counter."

robot:
  base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}   # T_world_herb_base, on the floor

furniture:   # solid boxes centred at their pose; size = full extents [x, y, z]
  # The floor, 6 x 6 m around the robot, top at z = 0: nothing may pass under the furniture
  # (a carried object once did, below a cabinet that stands on it).
  floor:       {size: [6.0, 6.0, 0.10], pose: {xyz: [0.0, 0.0, -0.05], rpy: [0, 0, 0]}}
  # Dining table: 0.74 m high (29"), 0.80 x 1.20 m top, 0.04 m thick, near edge 0.35 m in
  # front of the base so HERB's Segway base stays clear.
  table_top:   {size: [0.80, 1.20, 0.04], pose: {xyz: [0.75, 0.15, 0.72], rpy: [0, 0, 0]}}
  table_leg_1: {size: [0.05, 0.05, 0.70], pose: {xyz: [0.40, -0.40, 0.35], rpy: [0, 0, 0]}}
  table_leg_2: {size: [0.05, 0.05, 0.70], pose: {xyz: [0.40, 0.70, 0.35], rpy: [0, 0, 0]}}
  table_leg_3: {size: [0.05, 0.05, 0.70], pose: {xyz: [1.10, -0.40, 0.35], rpy: [0, 0, 0]}}
  table_leg_4: {size: [0.05, 0.05, 0.70], pose: {xyz: [1.10, 0.70, 0.35], rpy: [0, 0, 0]}}
  # Kitchen counter: standard 0.91 m (36") high, 0.64 m (25") deep, 1.20 m run, solid to the
  # floor, inner edge 0.51 m to the robot's right; wall behind it.
  counter:      {size: [1.20, 0.64, 0.91], pose: {xyz: [0.30, -0.83, 0.455], rpy: [0, 0, 0]}}
  kitchen_wall: {size: [1.20, 0.03, 2.40], pose: {xyz: [0.30, -1.165, 1.20], rpy: [0, 0, 0]}}

objects:
  kettle:
    # Stovetop kettle, body 0.18 m diameter x 0.20 m, 0.22 m with the lid knob; side handle
    # with a vertical grip bar 0.12 m long, 0.022 m thick, 0.039 m clear of the body;
    # spout opposite the handle. 1.3 kg = 0.8 kg steel + 0.5 l water.
    mass_kg: 1.3
    support: table_top
    pivot_xy_world: [0.490, -0.200]  # scripts/layout_scenes: 0.49 m in front of herb_base, -0.200 m to its left
    theta_initial_deg: 60            # world yaw of the object frame (+x = toward the handle)
    upright_tolerance_deg: 6         # paper, Sec. V-A
    handle: handle
    handle_axis: vertical
    geometry:   # object frame: on the pivot axis, z = 0 on the table top, +x toward the handle
      body:          {kind: cylinder, radius: 0.09, length: 0.20, pose: {xyz: [0, 0, 0.10], rpy: [0, 0, 0]}}
      lid_knob:      {kind: sphere, radius: 0.015, pose: {xyz: [0, 0, 0.205], rpy: [0, 0, 0]}}
      handle:        {kind: cylinder, radius: 0.011, length: 0.12, pose: {xyz: [0.14, 0, 0.13], rpy: [0, 0, 0]}}
      handle_top:    {kind: box, size: [0.06, 0.02, 0.015], pose: {xyz: [0.115, 0, 0.19], rpy: [0, 0, 0]}}
      handle_bottom: {kind: box, size: [0.06, 0.02, 0.015], pose: {xyz: [0.115, 0, 0.07], rpy: [0, 0, 0]}}
      spout:         {kind: cylinder, radius: 0.012, length: 0.12, pose: {xyz: [-0.125, 0, 0.12], rpy_deg: [0, -48, 0]}}
    # TSRs for the bh_grasp frame e (z out of the palm, x along the F1/F2 spread axis, y the
    # closing direction). w is the handle frame: origin on the bar axis at its middle,
    # x = up along the bar, z = toward the pivot (approach from outside the handle).
    # Power grasp: bar along hand x, grasp point on the bar axis; the hand may slide 2 cm
    # along the bar and swing +-30 deg around it (the paper's grasps differ only in roll).
    # The roll range follows the paper (Sec. V-B): the skillet's grasp set has the largest
    # range around its handle; a vertical bar has the body 4 cm behind it, and beyond about
    # +-25-30 deg of roll the closing fingers meet the body (hand shapes vs object, fcl).
    grasp_regions:
      power:
        T0_w: {xyz: [0.14, 0, 0.13], rpy_deg: [0, -90, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
        bounds: {xyz: [[-0.02, 0.02], [0, 0], [0, 0]], rpy_deg: [[-30, 30], [0, 0], [0, 0]]}
      power_flipped:   # the same, hand turned 180 deg about its approach axis (thumb swapped)
        T0_w: {xyz: [0.14, 0, 0.13], rpy_deg: [0, -90, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy_deg: [0, 0, 180]}
        bounds: {xyz: [[-0.02, 0.02], [0, 0], [0, 0]], rpy_deg: [[-30, 30], [0, 0], [0, 0]]}
    # No caging region: the planner generates caging grasps from the handle's geometry and the
    # hand's (pregrasp_planner/planners/rotation/caging_candidates.py).

destinations:
  counter:
    # Where the kettle's frame may end: on the counter top, within +-8 cm of a spot 0.27 m
    # from the counter's inner edge, up to 2 cm above it (released), any yaw, upright.
    surface: counter
    region:
      T0_w: {xyz: [0.35, -0.78, 0.91], rpy: [0, 0, 0]}
      Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
      bounds: {xyz: [[-0.08, 0.08], [-0.08, 0.08], [0.0, 0.02]], rpy_deg: [[0, 0], [0, 0], [-180, 180]]}

default_task: {object: kettle, destination: counter}
