"""
The benchmarks' verdicts: each figure beside its target, PASS or MISS.

Every line a benchmark prints is a figure with its target and verdict (``report``), a detail
under one (``detail``: indented), a markdown table whose rows carry a verdict, or a heading
(``#``); ``test/test_benchmarks.py`` holds every benchmark to that, in its quick mode.
"""


def verdict(ok):
    """Return 'PASS' or 'MISS'."""
    return 'PASS' if ok else 'MISS'


def report(figure, target, ok):
    """Print one figure with its target and verdict (flushed: benchmarks run long)."""
    print(f'{figure} [target {target}: {verdict(ok)}]', flush=True)


def detail(text):
    """Print a detail line under a figure (indented; flushed)."""
    print(f'  {text}', flush=True)


class Table:
    """
    A markdown table printed whole at the end, its rows gathered as they are measured.

    The nodes' log lines (a benchmark's injected faults make the driver report them, as it
    must) go to stderr while a benchmark runs; gathering the rows keeps them out of the table.
    """

    def __init__(self, *columns):
        self.columns = columns
        self.rows = []

    def add(self, *cells):
        """Add a row (its cells as text)."""
        self.rows.append(cells)

    def show(self):
        """Print the table (flushed)."""
        lines = ['| ' + ' | '.join(self.columns) + ' |', '|' + '---|' * len(self.columns)]
        lines += ['| ' + ' | '.join(str(cell) for cell in row) + ' |' for row in self.rows]
        print('\n'.join(lines), flush=True)


def add_quick_option(parser):
    """Add ``--quick``: a few samples of everything, to show the benchmark runs (make test)."""
    parser.add_argument('--quick', action='store_true',
                        help='a few samples of every figure, in seconds (what make test runs); '
                             'the figures then show that the benchmark runs, not what it '
                             'measures')


def quiet_logs():
    """
    Route the library's and canopen's Python logs through a ROS logger (as the nodes do).

    Faults the benchmarks inject make the driver and canopen report what happened (an SDO
    abort, a closed bus); through the ROS logger these are one formatted line each, and
    canopen's own records (what our reports already say) are debug. The nodes log warnings
    and errors only.
    """
    from crossstrip_ros.nodes.process import route_python_logging
    import rclpy.logging

    route_python_logging('bench')
    # The tables go to stdout; the nodes' info lines (each goal, each homing) would cut them
    # up on a terminal. Warnings and errors still show.
    for name in ('bench', 'crossstrip_driver', 'crossstrip_kinematics', 'crossstrip_trajectory',
                 'crossstrip_tracker'):
        rclpy.logging.set_logger_level(name, rclpy.logging.LoggingSeverity.WARN)
