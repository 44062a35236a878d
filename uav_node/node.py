"""The UAV node: one aircraft's agent (`UavAgent`, uav_node/agent.py) on the ROS 2 graph.

    ros2 run firefight uav_node --ros-args -p uav_id:=3 [-p policy:=DIR] [--params-file ros2_ws/params.yaml]
    python -m uav_node.node --ros-args -r __node:=uav_3 -r __ns:=/firefight -p uav_id:=3

Hears /firefight/layout, /firefight/world_state and /firefight/uav_<i>/task; publishes
/firefight/uav_<i>/command and /firefight/uav_<i>/status, every step (docs/interfaces.md).
Parameters: `uav_id` and those of firefight_ros/agent_node.py.
"""

from firefight_ros.agent_node import AgentNode
from firefight_ros.params import declare_index
from firefight_ros.run import main_for
from uav_node.agent import UavAgent


class UavNode(AgentNode):
    level = "ua"

    def __init__(self, **kwargs):
        super().__init__("uav_node", **kwargs)

    def declare_agent_id(self) -> int:
        return declare_index(self, "uav_id", self.scenario.n_uavs, "this UAV's index")

    def make_agent(self, agent_id, policy, greedy, boot):
        return UavAgent(agent_id, self.scenario, self.levels, policy, greedy, boot)


main = main_for(UavNode)

if __name__ == "__main__":
    main()
