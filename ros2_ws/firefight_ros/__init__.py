"""The node graph's shared rclpy glue (QoS, the agent-node base class, the container, the tools)."""
