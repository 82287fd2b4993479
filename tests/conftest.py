"""Session-wide test isolation.

Every test session gets its own ROS_DOMAIN_ID and limits DDS discovery to
localhost, so parallel runs (two CI jobs, a developer's demo) never see each
other. Child processes started by the tests inherit both variables.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")

if "UDV_TEST_DOMAIN_ID" in os.environ:
    _domain = int(os.environ["UDV_TEST_DOMAIN_ID"])
else:
    # 1..100: inside the range every RMW accepts with default ports.
    _domain = 1 + (os.getpid() * 7919) % 100
os.environ["ROS_DOMAIN_ID"] = str(_domain)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
