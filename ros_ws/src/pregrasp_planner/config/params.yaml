# Default ROS parameters of the planner nodes: every value equals its config dataclass's default
# (tests/unit/pregrasp_planner/test_config_params.py checks it), so loading this file unchanged
# changes nothing. Copy it, edit, and load it with
#     python -m pregrasp_planner.nodes.reach_planner --ros-args --params-file FILE.yaml
#     ros2 run pregrasp_planner reach_planner --ros-args --params-file FILE.yaml
#     scripts/start --params-file FILE.yaml          (every node reads its own section)
# or change one between goals: ros2 param set /reach_planner reach.time_limit_s 30.0
# A float must be written as a float (30.0, not 30); a refused value names the valid range.
# A goal's own non-zero setting (e.g. PlanReach time_limit_s) wins over the parameter; in a
# fetch the orchestrator sends fetch.planning_timeout_s as every stage's time_limit_s.
# Ranges are [lo, hi] as declared; "(" or ")" in a description marks an end the config refuses.
# The scene is not here: scripts/start passes -p scene:=S (a scene here would override it).


transition_selector:
  ros__parameters:
    selection:
      # orientation sampling step [deg]; 10 gives 36 orientations, the least allowed (0.1) 3600.
      # Range [0.1, 360.0].
      theta_step_deg: 10.0
      # grasps per grasp region, spread evenly over the rotation about the handle axis (the
      # region's roll bounds), as in Section V-A; at most 1000. Range [1, 1000].
      grasps_per_region: 3
      # threshold percentile t in (0, 100]. Range [0.0, 100.0].
      percentile: 10.0
      # "pregrasp" samples every theta; "direct" evaluates only theta_i.
      method: pregrasp
      # step of the IK solver's free-joint (J3) sweep [rad], at least 0.01 (~630 J3 values per
      # pose; a smaller step only multiplies the work). Range [0.01, 1.0].
      ik_free_step_rad: 0.1
      # with a destination, keep the configurations whose J1 travel to the destination is at
      # most the orientation's least travel plus this [rad] (inf keeps all, the paper's
      # selection). Range [0.0, inf].
      carry_travel_slack_rad: 1.0

rotation_planner:
  ros__parameters:
    rotation:
      # node expansions before giving up; 200 is the paper's limit (Sec. V-A). Range [1,
      # 1000000].
      max_expansions: 200
      # theta_step_deg, theta_spread_deg: object turn per step [deg], drawn uniformly from step
      # +- spread (clipped at the goal). Range [0.1, 45.0].
      theta_step_deg: 7.5
      # theta_step_deg, theta_spread_deg: object turn per step [deg], drawn uniformly from step
      # +- spread (clipped at the goal). Range [0.0, 45.0].
      theta_spread_deg: 2.5
      # theta steps drawn per expansion. Range [1, 20].
      theta_samples: 2
      # when no sampled step gives a valid child, the steps are halved and redrawn, down to this
      # turn [deg] (needed near wrist singularities). Range [0.01, 45.0].
      min_theta_step_deg: 1.0
      # caging grasps tried per theta step (the current one + neighbours). Range [1, 50].
      grasp_candidates: 3
      # neighbouring grasps tried per expansion with the object still (the hand re-grasps within
      # the cage); 0 disables. Range [0, 50].
      regrasp_candidates: 1
      # nearest IK solutions tried per grasp pose. Range [1, 50].
      ik_solutions: 3
      # largest max-norm joint change between nodes [rad]. Range [0.01, 3.0].
      max_joint_step_rad: 0.35
      # h per rad of remaining turn [rad of joint motion per rad]. Turning these objects by 1
      # rad takes 1.0-1.7 rad of joint-space (L2) motion (kettle, skillet), up to ~2.5 next to a
      # wrist singularity (watering can). 4.0 over-estimates that on purpose: a greedy, weighted
      # A* dives toward the goal and backtracks locally, which is what fits the paper's 200
      # expansions (1.3, the "true" ratio, runs out of expansions on the watering can; 4.0
      # succeeded on every seed tried, paths ~10-20 % longer than with 2.0). Range [0.0, 100.0].
      heuristic_weight: 4.0
      # interpolation_step_rad, interpolation_theta_deg: collision-check resolution along an
      # edge: max-norm joint motion [rad] / object turn [deg] between checked points. Range
      # [0.001, 0.5].
      interpolation_step_rad: 0.05
      # interpolation_step_rad, interpolation_theta_deg: collision-check resolution along an
      # edge: max-norm joint motion [rad] / object turn [deg] between checked points. Range
      # [0.01, 10.0].
      interpolation_theta_deg: 1.0
      # verify_step_rad, verify_theta_deg: the same for the final dense collision check of the
      # path found (refined where the hand skims furniture, :mod:`.dense_check`); an edge that
      # fails it is dropped and the search goes on. At 0.05 rad alone, 3 of 76 experiment
      # rotations had a fingertip graze the table between checked points. Range [0.0001, 0.5].
      verify_step_rad: 0.01
      # verify_step_rad, verify_theta_deg: the same for the final dense collision check of the
      # path found (refined where the hand skims furniture, :mod:`.dense_check`); an edge that
      # fails it is dropped and the search goes on. At 0.05 rad alone, 3 of 76 experiment
      # rotations had a fingertip graze the table between checked points. Range [0.001, 10.0].
      verify_theta_deg: 0.5
      # IK solutions per caging grasp kept as start (and goal feasibility) candidates, nearest
      # to the reference configuration first. Range [1, 100].
      start_solutions_per_grasp: 3
      # caging grasps with valid configurations that seed the search: grasps are tried nearest
      # the hand's pose at the reference configuration first (position [m] + 0.1 m per rad of
      # rotation), until this many gave starts. The geometric caging sets hold up to thousands
      # of grasps (the skillet's ~2300), and IK for every one of them took seconds; 40 grasps x
      # 3 solutions is still more starts than the search uses. Range [1, 20000].
      start_grasps: 40
      # closed_theta_deg, closed_q_rad: closed-set cells: a node whose (theta bin [deg], grasp,
      # q cell [rad]) was expanded is skipped. Range [0.01, 45.0].
      closed_theta_deg: 1.0
      # closed_theta_deg, closed_q_rad: closed-set cells: a node whose (theta bin [deg], grasp,
      # q cell [rad]) was expanded is skipped. Range [0.01, 10.0].
      closed_q_rad: 0.35
      # 'shortest' or 'both' (module docstring).
      direction: shortest
      # the IK solver's J3 sweep step [rad]. Range [0.01, 1.0].
      ik_free_step_rad: 0.1
      caging:
        # spacing of the grasp positions along the handle bar [m] (1 cm: a third of the 3.2 cm
        # finger width, so neighbouring grasps overlap on the bar). Range [0.001, 0.1].
        bar_step_m: 0.01
        # spacing of the approach directions around the bar [deg]; a full circle, so it must
        # divide 360. 10 deg: the kettle cages up to 50 deg of roll (its body blocks more),
        # which is what reaches it with the handle turned 20 deg away; 15 deg steps stop at 45
        # deg. Range [1.0, 180.0].
        roll_step_deg: 10.0
        # distances of the bar axis in front of the grasp origin along the approach [m]; those
        # that would put the bar outside the cage volume are skipped. 1.5-3 cm in 5 mm steps:
        # nearer the palm the fingertips reach past the bar into a body 3-4 cm behind it
        # (kettle, watering can), farther out the bar meets the curled distal links.
        standoffs_m: [0.015, 0.02, 0.025, 0.03]
        # pivot-angle perturbations [deg] checked in both directions.
        pivot_perturbations_deg: [2.0, 5.0]
        # hand translation perturbation along each grasp axis [m]. Range [0.0, 0.02].
        hand_offset_m: 0.003
        # hand rotation perturbation about each grasp axis [deg]. Range [0.0, 15.0].
        hand_tilt_deg: 3.0
        # pivot sweep step [deg]; at 0.25 m from the pivot, 1 deg moves the handle 4.4 mm, well
        # below the 2.2-3.2 cm finger and handle thicknesses, so no contact is stepped over.
        # Range [0.01, 5.0].
        sweep_step_deg: 1.0
        # a sweep this long without contact is an escape [deg]. Range [0.0, 90.0].
        sweep_limit_deg: 30.0
      # the caging preshapes (:data:`CAGING_PRESHAPES`) tried in this order, each with its own
      # caging set and search; the first that turns the object is the result (a fallback over
      # preshapes: the 'cage' hook first, as before the second preshape existed; a regrasp from
      # one preshape to the other is not modelled).
      hand_preshapes: [cage, spread_cage]
    approach:
      # wall-clock budget of one query [s] (the paper's 60 s), goal sampling, planning and
      # simplification included. Range [0.0, 1000000.0].
      time_limit_s: 60.0
      # shortcut and smooth the RRT path (OMPL ``simplifySolution``).
      simplify: true
      # at most this many goal configurations go to the planner (configuration goals: the first
      # ones, i.e. the cheapest of a selection; region goals: a seeded subset). Range [1,
      # 100000].
      max_goals: 200
      # grasp poses sampled over the grasp regions in region mode. Range [1, 100000].
      region_goal_samples: 60
      # RRTConnect extension step [rad]. 1.0 rather than 0.3: the reaches start far from the
      # object (home) and most of the space is free, so long extensions pay; measured over 21
      # region reaches 1.9 -> 0.73 s median (watering can 10-15 -> 2-3 s) and over 13 caging
      # approaches 1.1 -> 0.55 s, same successes. Range [0.0, 100.0].
      range_rad: 1.0
      # motion-check step as a fraction of the joint space's extent (~13.1 rad for the WAM:
      # 0.004 checks every ~0.05 rad, up to ~5 cm at the hand). Coarse on purpose: the dense
      # check at ``verify_step_rad`` catches what it misses and repairs that segment; 0.0015
      # doubled the median approach time (2.6 -> 1.0 s over 16 problems) for no change in
      # success. Range [1.0e-05, 0.1].
      validity_resolution: 0.004
      # step of the final dense check of the returned path [rad]. Range [0.0001, 1.0].
      verify_step_rad: 0.005
      # a start or goal this close outside a joint limit is clipped onto it (joint encoders and
      # rounding); farther out is an error [rad]. Range [0.0, 0.1].
      limit_tolerance_rad: 1.0e-06
      # free-joint sweep step of IK in region mode [rad]. Range [0.01, 1.0].
      ik_free_step_rad: 0.1
      # the returned path is resampled so that consecutive waypoints are at most this far apart
      # [rad] (a dense path, as the trajectory tools and the path validators expect); 0 returns
      # the simplified polyline's vertices only. Range [0.0, 10.0].
      output_step_rad: 0.05
      # configurations with J2 = 0 sampled (seeded) to find whether the shoulder can change
      # branch; if none is collision-free, goals across it are left out as unreachable
      # (:mod:`.shoulder`). 0: never leave them out; at most 10,000 (~0.25 s, not
      # interruptible). Range [0, 10000].
      shoulder_crossing_samples: 500

reach_planner:
  ros__parameters:
    reach:
      # wall-clock budget of one query [s] (the paper's 60 s), goal sampling, planning and
      # simplification included. Range [0.0, 1000000.0].
      time_limit_s: 60.0
      # shortcut and smooth the RRT path (OMPL ``simplifySolution``).
      simplify: true
      # at most this many goal configurations go to the planner (configuration goals: the first
      # ones, i.e. the cheapest of a selection; region goals: a seeded subset). Range [1,
      # 100000].
      max_goals: 200
      # grasp poses sampled over the grasp regions in region mode. Range [1, 100000].
      region_goal_samples: 60
      # RRTConnect extension step [rad]. 1.0 rather than 0.3: the reaches start far from the
      # object (home) and most of the space is free, so long extensions pay; measured over 21
      # region reaches 1.9 -> 0.73 s median (watering can 10-15 -> 2-3 s) and over 13 caging
      # approaches 1.1 -> 0.55 s, same successes. Range [0.0, 100.0].
      range_rad: 1.0
      # motion-check step as a fraction of the joint space's extent (~13.1 rad for the WAM:
      # 0.004 checks every ~0.05 rad, up to ~5 cm at the hand). Coarse on purpose: the dense
      # check at ``verify_step_rad`` catches what it misses and repairs that segment; 0.0015
      # doubled the median approach time (2.6 -> 1.0 s over 16 problems) for no change in
      # success. Range [1.0e-05, 0.1].
      validity_resolution: 0.004
      # step of the final dense check of the returned path [rad]. Range [0.0001, 1.0].
      verify_step_rad: 0.005
      # a start or goal this close outside a joint limit is clipped onto it (joint encoders and
      # rounding); farther out is an error [rad]. Range [0.0, 0.1].
      limit_tolerance_rad: 1.0e-06
      # free-joint sweep step of IK in region mode [rad]. Range [0.01, 1.0].
      ik_free_step_rad: 0.1
      # the returned path is resampled so that consecutive waypoints are at most this far apart
      # [rad] (a dense path, as the trajectory tools and the path validators expect); 0 returns
      # the simplified polyline's vertices only. Range [0.0, 10.0].
      output_step_rad: 0.05
      # configurations with J2 = 0 sampled (seeded) to find whether the shoulder can change
      # branch; if none is collision-free, goals across it are left out as unreachable
      # (:mod:`.shoulder`). 0: never leave them out; at most 10,000 (~0.25 s, not
      # interruptible). Range [0, 10000].
      shoulder_crossing_samples: 500
      # the hand's shape during the reach: 'open' to grasp, 'cage' for the approach to a caging
      # grasp (the hand is pre-shaped before it moves).
      hand_preshape: open

transport_planner:
  ros__parameters:
    transport:
      # wall-clock budget of the whole query. Range [0.0, 1000000.0].
      time_limit_s: 60.0
      # allowed object tilt, in (0, pi/2); None = the object's ``upright_tolerance_rad`` (the
      # paper: 6 deg kettle, 10 deg pan). Parameter value 0.0 = None. Range [0.0,
      # 1.5707963267948966].
      tolerance_rad: 0.0
      # object poses sampled in the destination region. Range [1, 100000].
      goal_samples: 60
      # valid goal configurations (the goal tree's roots). Range [1, 100000].
      max_goals: 40
      # J3 sweep step of the goal and carry IK. Range [0.01, 1.0].
      ik_free_step_rad: 0.2
      # lift_height_m / place_height_m: straight vertical lift at the start / descent at the end
      # (0 disables). Only the lift may bring the object closer than
      # ``collision.model.HELD_CLEARANCE_M`` to its support (it starts on it), so it must rise
      # at least that far; the descent ends that far above the destination surface and the
      # release drops the object from there. Range [0.0, 0.5].
      lift_height_m: 0.05
      # lift_height_m / place_height_m: straight vertical lift at the start / descent at the end
      # (0 disables). Only the lift may bring the object closer than
      # ``collision.model.HELD_CLEARANCE_M`` to its support (it starts on it), so it must rise
      # at least that far; the descent ends that far above the destination surface and the
      # release drops the object from there. Range [0.0, 0.5].
      place_height_m: 0.05
      # Cartesian step of the lift. Range [0.0001, 0.05].
      lift_step_m: 0.005
      # CBiRRT step and largest joint step (max-norm) between output points. Range [0.0, 0.5].
      max_step_rad: 0.05
      # validity-check spacing along each step while planning; the default (= max_step_rad)
      # checks step ends only, the final check catches what it misses. Range [0.0001, 0.5].
      edge_check_rad: 0.05
      # spacing (max-norm) of the final dense verification. Range [0.0001, 0.5].
      check_step_rad: 0.01
      # fraction of tol that projection keeps free (tol_inner = tol (1 - margin)). Range [0.0,
      # 1.0].
      margin: 0.15
      # constrained shortcut attempts on the path (0 = none). Range [0, 100000].
      shortcut_iterations: 30
      # try the greedy lift-carry-lower walk before CBiRRT.
      greedy_carry: true
      # probability that CBiRRT samples a comfortable upright configuration over the route
      # instead of a uniform joint configuration. Range [0.0, 1.0].
      task_space_bias: 0.5
      # greedy carry height above the higher end of the transport. Range [0.0, 1.0].
      carry_clearance_m: 0.05
      # carry_height_m / carry_margin_m: how far above the higher end / beside the ends the
      # task-space samples may lie. Range [0.0, 1.0].
      carry_height_m: 0.3
      # carry_height_m / carry_margin_m: how far above the higher end / beside the ends the
      # task-space samples may lie. Range [0.0, 1.0].
      carry_margin_m: 0.15
      # planning attempts when a path fails the final verification. Range [1, 100000].
      max_attempts: 3

orchestrator:
  ros__parameters:
    fetch:
      # time limit of each planning stage [s] when the goal's planning_timeout_s is 0 (sent as
      # time_limit_s to every rotation, reach and transport goal, so the reach and transport
      # configs judge it: in (0, 1e6]). Range [0.0, 1000000.0].
      planning_timeout_s: 60.0
      # time limit of each executed trajectory [s] when the goal's execution_timeout_s is 0; in
      # (0, 1e6]. Range [0.0, 1000000.0].
      execution_timeout_s: 120.0
      # time limit of the first reach to the selected configurations q_t when it can still be
      # retried to the whole grasp region [s] (capped by the planning timeout; the retry gets
      # the whole planning timeout); in (0, 3600]. Range [0.0, 3600.0].
      target_reach_time_limit_s: 2.5
