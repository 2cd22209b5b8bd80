"""The NDE graph's plumbing, shared by every node: what the graph is made of, not what it computes.

- :mod:`~shake_table_graph.topics`: topic names, run identity and tags (no rclpy: importable anywhere)
- :mod:`~shake_table_graph.qos`: the QoS of the per-step and latched topics
- :mod:`~shake_table_graph.parameters`: declaring validated ROS parameters
- :mod:`~shake_table_graph.answering`: the life cycle of a node that answers every table state
- :mod:`~shake_table_graph.runtime`: the one runtime (context, signals, executor, spin, bounded teardown)
- :mod:`~shake_table_graph.registry`: the graph's nodes, their packages, executables and process groups
- :mod:`~shake_table_graph.compose`: several nodes in one process (``--launch grouped`` and ``composed``)
"""
