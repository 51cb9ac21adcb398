# One sampled object orientation theta of transition selection (paper Section IV-B/C).
float64 theta_rad                 # object yaw about its pivot axis in the world, rad
int32 num_configurations          # N(theta): collision-free IK solutions over all grasps
float64 percentile_cost_per_newton  # percentile(c(theta), t), 1/N; +inf when N = 0
float64 score                     # s(theta) = percentile cost / N; +inf when infeasible
JointConfiguration[] configurations  # every feasible configuration at theta (may be empty)
float64[] costs_per_newton        # c(q) = 1/p(q) of each configuration, 1/N, same order
string infeasible_reason          # empty when N > 0; otherwise why theta has no configuration
int32 dropped_for_carry           # collision-free configurations not counted in N for their J1
                                  # travel to the destination (SelectTransition.destination)
