"""
``ros2 run crossstrip_ros testbed``: the whole system in one process on a virtual CAN bus.

Two simulated slide drives with the physical robot behind them (or the ideal one), the
simulated tracker that measures its tip, and the driver, kinematics and trajectory nodes, ready
for tip goals from other processes (``ros2 topic pub tip_goal ...``).
"""

import sys

from crossstrip_ros.demo import companions
from crossstrip_ros.driver.session import default_path, SessionRecord
from crossstrip_ros.nodes import driver_node, kinematics_node, tracker_node, trajectory_node
from crossstrip_ros.nodes.discovery import announce_often
from crossstrip_ros.nodes.driver_node import DriverNode
from crossstrip_ros.nodes.kinematics_node import KinematicsNode
from crossstrip_ros.nodes.parameter_names import stack_specs
from crossstrip_ros.nodes.process import run, wants_help
from crossstrip_ros.nodes.tracker_node import TrackerNode
from crossstrip_ros.nodes.trajectory_node import TrajectoryNode
from crossstrip_ros.slide_sim import VirtualDrives
from rclpy.parameter import Parameter

NAME = 'testbed'
SUMMARY = ('Runs the whole system in one process: two simulated CiA 402 slide drives on an '
           'in-process virtual CAN bus with the physical robot behind them (plant: physical, '
           'or ideal), the simulated tracker crossstrip_tracker publishing tip_measured, and '
           'the nodes crossstrip_driver, crossstrip_kinematics and crossstrip_trajectory '
           '(parameters as for each node). ' + companions.USAGE + '.')


class Testbed:
    """Simulated drives and the three nodes; ``nodes`` for an executor, ``close()`` at the end."""

    def __init__(self, channel=None, node_ids=(1, 2), simulation=None, with_tracker=True,
                 **node_kwargs):
        self._own_simulation = simulation is None
        if simulation is None:
            # One channel name for every run: the session record (keyed by node and bus) is
            # then one file per testbed driver, not one more per run (virtual buses are
            # per process: two testbed processes never meet on it).
            simulation = VirtualDrives(channel or 'testbed', node_ids)
        self.simulation = simulation
        self.channel = simulation.channel
        self.drives, self.host = simulation.drives, simulation.host
        self.driver = self.kinematics = self.trajectory = self.tracker = None
        # The driver opens the virtual bus itself, as it would open can0, so that a recover
        # can open it again after the interface failed.
        driver_kwargs = dict(node_kwargs, parameter_overrides=list(
            node_kwargs.get('parameter_overrides', ())) + [
            Parameter('can_interface', value='virtual'),
            Parameter('can_channel', value=self.channel)])
        try:
            self.driver = DriverNode(**driver_kwargs)
            if self._own_simulation:
                self._fresh_session()
            if with_tracker:
                self.tracker = TrackerNode(self.drives, self.driver.values['counts_per_meter'],
                                           self.driver.values['offsets'], **node_kwargs)
                self.host.listeners.append(self.tracker.link)
            self.kinematics = KinematicsNode(**node_kwargs)
            self.trajectory = TrajectoryNode(**node_kwargs)
        except Exception:
            self.close()
            raise

    def _fresh_session(self):
        """
        Record a clean stop for the driver: its simulated drives are born with this process.

        Nothing can have moved them since a previous run, killed or not; without this, a
        testbed killed once would not home at its next start (an unclean stop).
        """
        path = self.driver.values['session_file'] or default_path(
            self.driver.get_fully_qualified_name(), 'virtual', self.channel)
        try:
            SessionRecord(path).mark_stopped({})
        except OSError:
            pass                # the driver's configure says why the record cannot be written

    @property
    def nodes(self):
        """Return the nodes to spin."""
        return [n for n in (self.driver, self.kinematics, self.trajectory, self.tracker)
                if n is not None]

    def close(self):
        """Stop the driver (drives disabled), the simulated drives (if its own) and the bus."""
        if self.tracker is not None and self.tracker.link in self.host.listeners:
            self.host.listeners.remove(self.tracker.link)
        if self.driver is not None:
            self.driver.close()
        if self._own_simulation:
            self.simulation.close()


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros testbed``."""
    unique = list({spec.name: spec for spec in stack_specs()}.values())
    topics = driver_node.TOPICS + kinematics_node.TOPICS + trajectory_node.TOPICS \
        + tracker_node.TOPICS
    argv = sys.argv if argv is None else argv
    try:
        options, argv = companions.split_options(argv)
    except SystemExit as refused:       # argparse said why (a bad --live-view-port)
        return refused.code
    announce_often()                # the driver's participant: late joiners find it at once
    if wants_help(argv):
        return run(Testbed, argv, NAME, SUMMARY, unique, topics)
    started = companions.start(options, argv)
    try:
        return run(Testbed, argv, NAME, SUMMARY, unique, topics)
    finally:
        companions.stop(started)     # after the drives' stop: the record keeps it


if __name__ == '__main__':
    sys.exit(main())
