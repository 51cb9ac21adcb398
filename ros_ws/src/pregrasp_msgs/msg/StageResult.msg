# What one stage of a FetchObject run planned or did; the orchestrator publishes one per stage
# on /fetch_object/stage_results so that every run's MCAP recording holds the planners' output.
std_msgs/Header header
string run_id                 # label of the FetchObject run (also in the MCAP file name)
string stage                  # selection | approach | rotation | reach | grasp | transport | release | fetch
int32 error_code              # pregrasp_msgs/ErrorCode
string error_message
trajectory_msgs/JointTrajectory trajectory  # planned arm trajectory (empty for selection/grasp)
float64[] object_theta_rad    # object orientation along `trajectory` (rotation), rad
string hand_preshape          # approach: pre_cage | pre_spread_cage (it closes to the cage where it ends); rotation: cage | spread_cage;
                              # grasp: closed_on_object (each finger stopped where it touched the
                              # object: PlanReach's grasp_hand); release: open; '' for reach (open)
                              # and transport (the grasp's hand)
float64 theta_rad             # selection: theta_t; otherwise the object's orientation, rad
pregrasp_msgs/TransitionCandidate[] candidates  # selection: every sampled theta with N(theta) and
                              # s(theta), so a recording holds the scores (their configurations and
                              # costs are left out: the SelectTransition result has them); else empty
float64 planning_time_s       # s
float64 execution_time_s      # s, as in StageTiming: arm and hand motion (0 when plan-only)
