"""Upright transport: CBiRRT (`cbirrt`) on the keep-upright constraint (`upright_constraint`)
from the grasp to a goal region at the destination (`goals`), run by `planner`; its settings
are in `config`."""
