# Parameters of diagnostic_aggregator's aggregator_node for two monitor nodes, one per
# bridge, each started in its namespace with diagnostics_use_fqn: true (doc/node.md,
# "Several nodes"). /diagnostics_agg then holds the tree Stays/Bridge A, Stays/Bridge B.
#   ros2 run diagnostic_aggregator aggregator_node --ros-args \
#       --params-file config/diagnostic_aggregator.yaml
# Written by cable_gallop_ros.diagnostic_groups.analyzers({"Bridge A": "/bridge_a",
# "Bridge B": "/bridge_b"}); test_diagnostic_groups checks that every status of two such
# nodes falls in exactly one group.
analyzers:
  ros__parameters:
    path: Stays
    bridge_a:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Bridge A
      startswith: [/bridge_a/]
    bridge_b:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Bridge B
      startswith: [/bridge_b/]
