"""The command-centre node: the CCA (`CommandCentreAgent`, command_center_node/agent.py) on the
ROS 2 graph.

    ros2 run firefight command_center_node [--ros-args -p policy:=DIR]
    python -m command_center_node.node --ros-args -r __node:=cca -r __ns:=/firefight

Hears /firefight/layout, /firefight/world_state, /firefight/events and every
/firefight/ba_<j>/summary; publishes /firefight/cca/assignment at its decision steps
(docs/interfaces.md). Parameters: those of firefight_ros/agent_node.py.
"""

from command_center_node.agent import CommandCentreAgent
from firefight_ros.agent_node import AgentNode
from firefight_ros.run import main_for


class CommandCentreNode(AgentNode):
    level = "cca"

    def __init__(self, **kwargs):
        super().__init__("command_center_node", **kwargs)

    def declare_agent_id(self) -> int:
        return 0

    def make_agent(self, agent_id, policy, greedy, boot):
        return CommandCentreAgent(self.scenario, self.levels, policy, greedy, boot)


main = main_for(CommandCentreNode)

if __name__ == "__main__":
    main()
