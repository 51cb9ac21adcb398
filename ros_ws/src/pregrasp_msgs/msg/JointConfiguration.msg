# One arm configuration, in the joint order of the WAM (wam_j1 .. wam_j7).
float64[] positions  # rad
