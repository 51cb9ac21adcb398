"""Test configuration: import the packages from the source tree (no colcon build needed for
the plain-Python library), and keep ROS traffic of this run on localhost in its own domain."""
from __future__ import annotations

import os
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
for _setup in sorted((REPO_ROOT / "ros_ws" / "src").glob("*/setup.py")):
    _path = str(_setup.parent)
    if _path not in sys.path:
        sys.path.insert(0, _path)

os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
