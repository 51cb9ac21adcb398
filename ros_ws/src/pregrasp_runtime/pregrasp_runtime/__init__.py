"""The process loop every node of the graph runs in (`node_runtime.run_nodes`)."""
