# Error codes carried by every result of this package as `int32 error_code`.
# 0 is success; every other value names what went wrong; `error_message` says why in words.
# Ranges: 1-9 the goal itself, 10-19 the start state, 20-29 transition selection,
# 30-39 pre-grasp rotation, 40-49 reach/transport planning, 50-59 execution, 60-69 the graph.

int32 SUCCESS = 0

int32 INVALID_GOAL = 1            # malformed goal: empty, non-finite or out-of-range fields
int32 UNKNOWN_OBJECT = 2          # object name not in the loaded scene
int32 UNKNOWN_DESTINATION = 3     # destination name not in the loaded scene
int32 CANCELED = 4                # the goal was canceled by the client
int32 TIMEOUT = 5                 # a stage did not finish within its time limit

int32 START_IN_COLLISION = 10     # the start configuration collides
int32 START_OUT_OF_LIMITS = 11    # the start configuration violates joint limits
int32 INVALID_JOINTS = 12         # wrong joint names or count

int32 NO_FEASIBLE_ORIENTATION = 20  # the object collides with the world at every sampled theta
int32 NO_IK_SOLUTION = 21           # no IK solution for any grasp at any feasible theta
int32 ALL_IK_IN_COLLISION = 22      # IK solutions exist but every one collides

int32 NOT_CAGEABLE = 30           # no collision-free caging grasp at the start or target theta, or on a stretch of the way
int32 EXPANSIONS_EXHAUSTED = 31   # randomized A* ran out of expansions before reaching theta_t

int32 PLANNING_FAILED = 40        # the sampling-based planner found no path in its time limit
int32 GOAL_UNREACHABLE = 41       # no valid goal configuration (all goals invalid / region empty)
int32 GOAL_IN_COLLISION = 42      # every goal configuration collides

int32 EXECUTION_FAILED = 50       # the simulator could not execute the trajectory
int32 INVALID_TRAJECTORY = 51     # trajectory malformed (names, non-finite, times not increasing)
int32 TRAJECTORY_START_MISMATCH = 52  # first point too far from the current state
int32 LIMIT_VIOLATION = 53        # a point violates position or velocity limits

int32 BUSY = 60                   # the server is serving another goal
int32 NODE_UNAVAILABLE = 61       # a node the orchestrator needs did not answer
int32 INTERNAL_ERROR = 99         # a bug: the message holds the exception text
