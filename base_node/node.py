"""The base node: one base's agent (`BaseAgent`, base_node/agent.py) on the ROS 2 graph.

    ros2 run firefight base_node --ros-args -p base_id:=1 [-p policy:=DIR]
    python -m base_node.node --ros-args -r __node:=ba_1 -r __ns:=/firefight -p base_id:=1

Hears /firefight/layout, /firefight/world_state, /firefight/events, /firefight/cca/assignment and
its UAVs' /firefight/uav_<i>/status; publishes each of its UAVs' /firefight/uav_<i>/task and
/firefight/ba_<j>/summary at its decision steps (docs/interfaces.md).
Parameters: `base_id` and those of firefight_ros/agent_node.py.
"""

from base_node.agent import BaseAgent
from firefight_ros.agent_node import AgentNode
from firefight_ros.params import declare_index
from firefight_ros.run import main_for


class BaseNode(AgentNode):
    level = "ba"

    def __init__(self, **kwargs):
        super().__init__("base_node", **kwargs)

    def declare_agent_id(self) -> int:
        return declare_index(self, "base_id", self.scenario.n_bases, "this base's index")

    def make_agent(self, agent_id, policy, greedy, boot):
        return BaseAgent(agent_id, self.scenario, self.levels, policy, greedy, boot)


main = main_for(BaseNode)

if __name__ == "__main__":
    main()
