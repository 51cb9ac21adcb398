# Fig. 3(b) of Chang, Srinivasa & Pollard (ICRA 2010): move the skillet pan from the table to
# the counter. Scene file format version 1; conventions as in kettle_counter.yaml (SI units,
# world z up, rpy fixed-axis X-Y-Z in rad unless the key ends in _deg).
#
# Layout (world = herb_base): HERB faces +x, right shoulder at (0.079, -0.189, 0.915); dining
# table in front, counter on the right. The pan's handle points away from the robot
# (theta_i = -10 deg): its grip is ~0.85 m from the shoulder horizontally, so the arm would be
# at full stretch (or out of reach) to grasp it there.
# How far in front of the robot the object stands is not hand-set: scripts/layout_scenes
# (pregrasp_planner/scene_layout.py) puts it at the nearest placement at which no direct
# grasp with the handle pointing straight away has a collision-free IK solution (issue 12).
version: 1
name: skillet_counter
description: "Fig. 3(b): skillet pan from the dining table to the kitchen counter."

robot:
  base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}

furniture:
  # The floor, 6 x 6 m around the robot, top at z = 0: nothing may pass under the furniture
  # (a carried object once did, below a cabinet that stands on it).
  floor:       {size: [6.0, 6.0, 0.10], pose: {xyz: [0.0, 0.0, -0.05], rpy: [0, 0, 0]}}
  # Dining table 0.74 m high, 0.80 x 1.20 m, 0.04 m top; near edge 0.35 m in front of the base.
  table_top:   {size: [0.80, 1.20, 0.04], pose: {xyz: [0.75, 0.15, 0.72], rpy: [0, 0, 0]}}
  table_leg_1: {size: [0.05, 0.05, 0.70], pose: {xyz: [0.40, -0.40, 0.35], rpy: [0, 0, 0]}}
  table_leg_2: {size: [0.05, 0.05, 0.70], pose: {xyz: [0.40, 0.70, 0.35], rpy: [0, 0, 0]}}
  table_leg_3: {size: [0.05, 0.05, 0.70], pose: {xyz: [1.10, -0.40, 0.35], rpy: [0, 0, 0]}}
  table_leg_4: {size: [0.05, 0.05, 0.70], pose: {xyz: [1.10, 0.70, 0.35], rpy: [0, 0, 0]}}
  # Kitchen counter 0.91 m high, 0.64 m deep, 1.20 m run, on the robot's right; wall behind.
  counter:      {size: [1.20, 0.64, 0.91], pose: {xyz: [0.30, -0.83, 0.455], rpy: [0, 0, 0]}}
  kitchen_wall: {size: [1.20, 0.03, 2.40], pose: {xyz: [0.30, -1.165, 1.20], rpy: [0, 0, 0]}}

objects:
  skillet:
    # 10" skillet: pan 0.26 m diameter, 0.05 m deep; straight handle 0.20 m long (from the
    # rim), 0.025 m thick, horizontal, radial out from the pan, its axis 0.085 m above the
    # table, on a riser at the rim (skillet handles rise from the rim). Not at the rim's
    # 0.045 m: a BarrettHand closing on a bar that low from above sweeps its fingertips 25 mm
    # through the table before they reach it (collision/finger_closure.py; issue 13 item 2).
    # 1.2 kg (aluminium-clad steel).
    mass_kg: 1.2
    support: table_top
    pivot_xy_world: [0.670, -0.050]  # scripts/layout_scenes: 0.67 m in front of herb_base, -0.050 m to its left
    theta_initial_deg: -10           # handle (object +x) pointing away from the robot
    upright_tolerance_deg: 10        # paper, Sec. V-A
    handle: handle
    handle_axis: horizontal
    geometry:   # object frame: pan centre, z = 0 on the table, +x along the handle
      pan:    {kind: cylinder, radius: 0.13, length: 0.05, pose: {xyz: [0, 0, 0.025], rpy: [0, 0, 0]}}
      handle: {kind: cylinder, radius: 0.0125, length: 0.20, pose: {xyz: [0.22, 0, 0.085], rpy_deg: [0, 90, 0]}}
      riser:  {kind: box, size: [0.03, 0.025, 0.045], pose: {xyz: [0.135, 0, 0.0625], rpy: [0, 0, 0]}}
    # TSRs for the bh_grasp frame. w is the handle frame: origin on the handle axis 0.25 m from
    # the pan centre (the outer half of the handle, where a hand holds it), x = along the
    # handle (outward), z = down (palm from above). Power grasp: handle along hand x, grasp
    # point on the axis, +-3 cm along the handle, +-90 deg of roll about it: the paper's skillet
    # grasp set has the largest range of hand poses around the handle (Sec. V-B), from one side
    # over the top to the other; rolls at which the open hand meets the table are refused by the collision check.
    grasp_regions:
      power:
        T0_w: {xyz: [0.25, 0, 0.085], rpy_deg: [180, 0, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
        bounds: {xyz: [[-0.03, 0.03], [0, 0], [0, 0]], rpy_deg: [[-90, 90], [0, 0], [0, 0]]}
      power_flipped:   # hand turned 180 deg about its approach axis (thumb on the other side)
        T0_w: {xyz: [0.25, 0, 0.085], rpy_deg: [180, 0, 0]}
        Tw_e: {xyz: [0, 0, 0], rpy_deg: [0, 0, 180]}
        bounds: {xyz: [[-0.03, 0.03], [0, 0], [0, 0]], rpy_deg: [[-90, 90], [0, 0], [0, 0]]}
    # No caging region: the planner generates caging grasps from the handle's geometry and the
    # hand's (pregrasp_planner/planners/rotation/caging_candidates.py).

destinations:
  counter:
    # Pan centre on the counter top within +-6 cm of a spot mid-depth, up to 2 cm above it,
    # any yaw (the handle may overhang the front edge, as pans on counters do), upright.
    surface: counter
    region:
      T0_w: {xyz: [0.40, -0.80, 0.91], rpy: [0, 0, 0]}
      Tw_e: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
      bounds: {xyz: [[-0.06, 0.06], [-0.06, 0.06], [0.0, 0.02]], rpy_deg: [[0, 0], [0, 0], [-180, 180]]}

default_task: {object: skillet, destination: counter}
