# diagnostic_aggregator analyzers for the crossstrip_ros stack (apt path: ros-jazzy-diagnostic-aggregator).
#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file config/diagnostic_aggregator.yaml
# The driver publishes per axis ("crossstrip_driver: q1", "... q2") and for the bus
# ("crossstrip_driver: bus"); the trajectory node its servo ("crossstrip_trajectory: servo").
# In a namespace the topic is <ns>/diagnostics and the names start "<ns>/": run the aggregator
# in that namespace (-r __ns:=/left), or remap every robot's onto one global topic
# (-r diagnostics:=/diagnostics on the driver and trajectory processes): "contains" matches both.
analyzers:
  ros__parameters:
    path: CrossStrip
    driver:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Driver
      contains: ['crossstrip_driver: ']
      timeout: 5.0          # s: the driver sends at diagnostics_rate (1 Hz) and on each change
    servo:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Trajectory
      contains: ['crossstrip_trajectory: ']
      timeout: -1.0         # the servo speaks on each change only: an idle servo is not stale
