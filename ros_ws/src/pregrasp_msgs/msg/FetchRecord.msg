# A FetchObject goal or result as a topic message, on /fetch_object/runs. Action goals and
# results travel over the action's services, which recordings do not hold; the orchestrator
# publishes the goal once its recording has started and the result before it stops it, so
# every run's MCAP file holds both (a goal refused for its own fields has no file of its own).
std_msgs/Header header
string run_id                 # label of the FetchObject run (also in the MCAP file name)
string goal_id                # the action goal's UUID, hex
string event                  # "goal" or "result"
# The goal as sent (FetchObject.action).
string object_name
string destination            # "" = the scene's default destination
string method                 # "" = pregrasp
bool plan_only
uint32 seed
float64 planning_timeout_s    # s; 0 = default
float64 execution_timeout_s   # s; 0 = default
# The result (event "result"; FetchObject.action), except recording_status, which is known only
# after the recording has stopped.
bool success
int32 error_code              # pregrasp_msgs/ErrorCode
string error_message
string failed_stage
float64 theta_initial_rad     # rad
float64 theta_target_rad      # rad
bool rotation_used
bool rotation_fell_back
bool reach_widened
string transport_refusal
float64 transport_path_cost   # rad/N
string mcap_path
