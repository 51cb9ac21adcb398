"""Where theta_t is chosen: the paper's Section IV-B/C transition selection (`transition`:
sample orientations, grasps and IK, score s = percentile(c, t) / N), evaluated in batches and
cached on the planning context (`orientations`, `cache`; what the cache keys hold is listed in
`cache`), its config and result types (`candidate`), and the J1-travel filter that drops grasps
the arm cannot carry to the destination in time (`carry_travel`)."""
