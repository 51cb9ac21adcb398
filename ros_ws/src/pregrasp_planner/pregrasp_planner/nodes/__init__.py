"""ROS 2 nodes: thin adapters from action goals to the planning library."""
