"""The benchmarks' verdicts: each figure beside its target, PASS or MISS."""


def verdict(ok):
    """Return 'PASS' or 'MISS'."""
    return 'PASS' if ok else 'MISS'


def report(figure, target, ok):
    """Print one figure with its target and verdict (flushed: benchmarks run long)."""
    print(f'{figure} [target {target}: {verdict(ok)}]', flush=True)


def quiet_logs():
    """
    Route the library's and canopen's Python logs through a ROS logger (as the nodes do).

    Faults the benchmarks inject make the driver and canopen report what happened (an SDO
    abort, a closed bus); through the ROS logger these are one formatted line each, and
    canopen's own records (what our reports already say) are debug. The nodes log warnings
    and errors only.
    """
    from crossstrip_ros.nodes.lifecycle import route_python_logging
    import rclpy.logging

    route_python_logging('bench')
    # The tables go to stdout; the nodes' info lines (each goal, each homing) would cut them
    # up on a terminal. Warnings and errors still show.
    for name in ('bench', 'crossstrip_driver', 'crossstrip_kinematics', 'crossstrip_trajectory',
                 'crossstrip_tracker'):
        rclpy.logging.set_logger_level(name, rclpy.logging.LoggingSeverity.WARN)
