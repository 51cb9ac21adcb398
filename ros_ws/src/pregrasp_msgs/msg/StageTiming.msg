# Time spent in one stage of a fetch.
string stage                 # selection | rotation | reach | grasp | transport | release
float64 planning_time_s      # s, wall clock spent planning this stage (0 when not planned)
float64 execution_time_s     # s, from sending the stage to the simulator to its result: arm and hand motion (0 when plan-only)
