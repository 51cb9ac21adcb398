"""The arm's kinematics: analytic IK with every solution per pose (`ik`), the grasp frame's
forward kinematics (`forward`) and the payload cost of a grasp posture, the paper's Eqs. (1)-(3)
(`payload`)."""
