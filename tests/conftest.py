"""Test configuration: keep ROS traffic of this run on localhost in its own domain.

The workspace packages are imported from the source tree through PYTHONPATH, which
scripts/_env.sh sets (scripts/test sources it); run the tests with scripts/test."""
from __future__ import annotations

import os

os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
