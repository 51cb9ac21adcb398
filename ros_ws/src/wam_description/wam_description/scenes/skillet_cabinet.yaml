# Fig. 3(a) of Chang, Srinivasa & Pollard (ICRA 2010): put the skillet pan away in the cabinet.
# Scene file format version 1; conventions as in kettle_counter.yaml (SI units, world z up,
# rpy fixed-axis X-Y-Z in rad unless the key ends in _deg).
#
# Layout (world = herb_base): HERB faces +x, right shoulder at (0.079, -0.189, 0.915). Dining
# table in front; to the robot's right an open shelf cabinet whose shelf is at 0.95 m, about
# shoulder height, opening toward the robot (+y). The pan starts with its handle turned away
# (theta_i = 25 deg).
# How far in front of the robot the object stands is not hand-set: scripts/layout_scenes
# (pregrasp_planner/scene_layout.py) puts it at the nearest placement at which no direct
# grasp with the handle pointing straight away has a collision-free IK solution (issue 12).
version: 1
name: skillet_cabinet
description: "Fig. 3(a): skillet pan from the dining table into an open cabinet shelf."

robot:
  base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}

furniture:
  # The floor, 6 x 6 m around the robot, top at z = 0: nothing may pass under the furniture
  # (a carried object once did, below a cabinet that stands on it).
  floor:       {size: [6.0, 6.0, 0.10], pose: {xyz: [0.0, 0.0, -0.05], rpy: [0, 0, 0]}}
  # Dining table 0.74 m high, 0.80 x 1.20 m, 0.04 m top.
  table_top:   {size: [0.80, 1.20, 0.04], pose: {xyz: [0.75, 0.15, 0.72], rpy: [0, 0, 0]}}
  table_leg_1: {size: [0.05, 0.05, 0.70], pose: {xyz: [0.40, -0.40, 0.35], rpy: [0, 0, 0]}}
  table_leg_2: {size: [0.05, 0.05, 0.70], pose: {xyz: [0.40, 0.70, 0.35], rpy: [0, 0, 0]}}
  table_leg_3: {size: [0.05, 0.05, 0.70], pose: {xyz: [1.10, -0.40, 0.35], rpy: [0, 0, 0]}}
  table_leg_4: {size: [0.05, 0.05, 0.70], pose: {xyz: [1.10, 0.70, 0.35], rpy: [0, 0, 0]}}
  # Open shelf cabinet (a sideboard with an open hutch): 0.74 m wide, 0.42 m deep; solid base
  # up to the shelf at 0.95 m; hutch inside 0.70 wide x 0.40 deep x 0.40 high, 2 cm panels,
  # open at the front (y = -0.50, facing the robot's side).
  cabinet_base:       {size: [0.74, 0.42, 0.95], pose: {xyz: [0.40, -0.71, 0.475], rpy: [0, 0, 0]}}
  cabinet_side_near:  {size: [0.02, 0.42, 0.40], pose: {xyz: [0.04, -0.71, 1.15], rpy: [0, 0, 0]}}
  cabinet_side_far:   {size: [0.02, 0.42, 0.40], pose: {xyz: [0.76, -0.71, 1.15], rpy: [0, 0, 0]}}
  cabinet_back:       {size: [0.70, 0.02, 0.40], pose: {xyz: [0.40, -0.91, 1.15], rpy: [0, 0, 0]}}
  cabinet_top:        {size: [0.74, 0.42, 0.02], pose: {xyz: [0.40, -0.71, 1.36], rpy: [0, 0, 0]}}

objects:
  skillet:
    # 10" skillet: pan 0.26 m diameter, 0.05 m deep; handle 0.20 m long, 0.025 m thick,
    # horizontal, radial out from the pan, its axis 0.085 m above the table on a riser at the
    # rim (see skillet_counter.yaml for why not lower). 1.2 kg.
    mass_kg: 1.2
    support: table_top
    pivot_xy_world: [0.650, 0.050]   # scripts/layout_scenes: 0.65 m in front of herb_base, +0.050 m to its left
    theta_initial_deg: 25            # handle pointing away from the robot
    upright_tolerance_deg: 10        # paper, Sec. V-A
    handle: handle
    handle_axis: horizontal
    geometry:
      pan:    {kind: cylinder, radius: 0.13, length: 0.05, pose: {xyz: [0, 0, 0.025], rpy: [0, 0, 0]}}
      handle: {kind: cylinder, radius: 0.0125, length: 0.20, pose: {xyz: [0.22, 0, 0.085], rpy_deg: [0, 90, 0]}}
      riser:  {kind: box, size: [0.03, 0.025, 0.045], pose: {xyz: [0.135, 0, 0.0625], rpy: [0, 0, 0]}}
    # Handle frame w: on the handle axis 0.25 m from the centre, x outward along the handle,
    # z down (palm from above). See skillet_counter.yaml.
    grasp_regions:
      power:
        T0_w: {xyz: [0.25, 0, 0.085], rpy_deg: [180, 0, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
        bounds: {xyz: [[-0.03, 0.03], [0, 0], [0, 0]], rpy_deg: [[-90, 90], [0, 0], [0, 0]]}
      power_flipped:
        T0_w: {xyz: [0.25, 0, 0.085], rpy_deg: [180, 0, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy_deg: [0, 0, 180]}
        bounds: {xyz: [[-0.03, 0.03], [0, 0], [0, 0]], rpy_deg: [[-90, 90], [0, 0], [0, 0]]}
    # No caging region: the planner generates caging grasps from the handle's geometry and the
    # hand's (pregrasp_planner/planners/rotation/caging_candidates.py).

destinations:
  cabinet:
    # Pan centre on the shelf 0.20 m behind the opening, handle sticking out of the front
    # (region x axis = world +y = out of the cabinet). Yaw is limited to +-30 deg about that:
    # a 0.32 m pan-plus-handle cannot turn inside a 0.40 m deep shelf.
    surface: cabinet_base
    region:
      T0_w: {xyz: [0.40, -0.70, 0.95], rpy_deg: [0, 0, 90]}
      Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
      bounds: {xyz: [[-0.03, 0.03], [-0.05, 0.05], [0.0, 0.02]], rpy_deg: [[0, 0], [0, 0], [-30, 30]]}

default_task: {object: skillet, destination: cabinet}
