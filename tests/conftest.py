"""Every ROS participant a test starts (its own watchers, publishers and tools, and the graphs it
launches) discovers only on this machine: no traffic leaves loopback."""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
