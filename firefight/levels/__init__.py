"""The level layer: what every level's agent shares (the decision schedule, masked heads, the
capacities and intervals of levels.yaml, entity slots, the observation spec and its hash). Below the
three levels (command_center_node/, base_node/, uav_node/) and everything that drives them."""
