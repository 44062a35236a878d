"""Run one episode on the firefight ROS 2 graph and print its metrics (firefight_ros/launcher.py):

    python ros2_ws/launch.py --suite static --seed 0 [--policy DIR] [--composed] [--json out.json]
"""

import sys

from firefight_ros.launcher import main

if __name__ == "__main__":
    sys.exit(main())
