"""
A client of the trajectory node: tip goals out, their goal_status in (for scripts and CLIs).

Like :class:`~crossstrip_ros.clients.joints.JointClient` it runs in a script's thread while
its node spins elsewhere; every wait is on a condition its callback notifies.
"""

import itertools
import threading
import time

from crossstrip_ros.nodes import qos
from crossstrip_ros.trajectory.goals import goal_id_from_stamp, TERMINAL
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped


class GoalClient:
    """
    Send tip goals on ``tip_goal``; follow each goal's states on ``goal_status``.

    With ``publish`` false it only listens (the goals go through the ``move_tip`` action).
    """

    def __init__(self, node, frame='crossstrip_base', publish=True):
        self.node = node
        self.frame = frame
        self._changed = threading.Condition()
        self._history = {}           # goal id -> [DiagnosticStatus]
        self._counter = itertools.count(1)
        self.goals = node.create_publisher(PointStamped, 'tip_goal', qos.COMMANDS) \
            if publish else None
        node.create_subscription(DiagnosticStatus, 'goal_status', self._on_status,
                                 qos.GOAL_STATUS)

    def _on_status(self, msg):
        with self._changed:
            self._history.setdefault(msg.hardware_id, []).append(msg)
            self._changed.notify_all()

    def target(self, x, z, y=0.0):
        """Return a goal stamped now (unique per client) and its goal id."""
        msg = PointStamped()
        stamp = self.node.get_clock().now()
        # Nanoseconds made unique per goal, should two goals share a clock tick.
        sec, nanosec = divmod(stamp.nanoseconds + next(self._counter), 10 ** 9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int(nanosec)
        msg.header.frame_id = self.frame
        msg.point.x, msg.point.y, msg.point.z = float(x), float(y), float(z)
        return msg, goal_id_from_stamp(int(sec), int(nanosec))

    def send(self, x, z, y=0.0):
        """Publish a goal stamped now (unique per client); return its goal id."""
        msg, goal_id = self.target(x, z, y)
        self.goals.publish(msg)
        return goal_id

    def wait_listener(self, timeout):
        """
        Return True once a trajectory node subscribes ``tip_goal`` (False after ``timeout`` s).

        A goal published before the match is lost to discovery, never answered.
        """
        deadline = time.monotonic() + timeout
        while self.goals.get_subscription_count() == 0:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)        # pace: DDS matching has no event to wait on here
        return True

    def history(self, goal_id):
        """Return the goal's statuses so far."""
        with self._changed:
            return list(self._history.get(goal_id, []))

    def wait(self, goal_id, timeout, on_status=None):
        """
        Wait for the goal's terminal status; return it, or None after ``timeout`` s.

        ``on_status(status)`` is called for every status as it comes (in this thread).
        """
        deadline = time.monotonic() + timeout
        seen = 0
        with self._changed:
            while True:
                statuses = self._history.get(goal_id, [])
                for status in statuses[seen:]:
                    if on_status is not None:
                        on_status(status)
                    if status.message in TERMINAL:
                        return status
                seen = len(statuses)
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    return None
                self._changed.wait(remaining)


def status_values(status):
    """Return a goal_status's KeyValues as a dict of strings."""
    return {kv.key: kv.value for kv in status.values}
