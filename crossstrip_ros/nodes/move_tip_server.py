"""
The ``move_tip`` action of the trajectory node (crossstrip_interfaces/action/MoveTip).

An action goal is a tip goal like one on ``tip_goal``: the node's one GoalExecutor takes it, so
there is one goal at a time and a new goal of either kind preempts the running one, and
goal_status reports it as every goal. This part maps the executor's statuses onto the action's
goal handles:

- a goal is judged in the goal callback and executed once accepted (rclpy.action's and
  joint_trajectory_controller's convention: nothing moves before the client heard
  ``accepted``). One the executor refuses (the driver not ready, a bad frame, unreachable) is
  rejected by the action server; the reason is logged and on goal_status (a rejected action
  goal has no result), and the goal that runs is not disturbed. One that must wait for the
  driver's first state is accepted and ends ``rejected`` in its result if the driver does not
  come;
- feedback at each change of phase and at most every ``FEEDBACK_PERIOD`` while it runs;
- cancel: the slides brake to a hold and the goal ends CANCELED once they stand still;
- the result is the goal's terminal status: SUCCEEDED for ``succeeded``, CANCELED for a
  requested cancel, ABORTED for everything else (``preempted``, ``aborted``, ...), with the
  state and the reason in the result.

Every callback returns at once: the execute callback awaits a Future the statuses complete.
"""

import math
import time

from crossstrip_interfaces.action import MoveTip
from crossstrip_ros.trajectory import goal_id_from_stamp, TipGoal
from crossstrip_ros.trajectory.goals import CANCELED, EXECUTING, SUCCEEDED
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

FEEDBACK_PERIOD = 0.1      # s between feedback messages within one phase


class _Tracked:
    """An action goal the executor knows: its handle and the Future of its terminal status."""

    def __init__(self, goal_id):
        self.goal_id = goal_id
        self.handle = None
        self.goal = None                  # the TipGoal, executed once accepted
        self.ended = Future()
        self.last_feedback = -math.inf


class MoveTipServer:
    """The action server of ``move_tip`` on a TrajectoryNode (its goals, submit and _apply)."""

    def __init__(self, node):
        self._node = node
        self._tracked = {}             # goal id -> _Tracked, until the result is sent
        self._by_uuid = {}             # the action's goal UUID -> goal id
        self._taking = None            # (request, goal id) from the goal to the accept callback
        self._server = ActionServer(node, MoveTip, 'move_tip', execute_callback=self._execute,
                                    goal_callback=self._on_goal,
                                    handle_accepted_callback=self._on_accepted,
                                    cancel_callback=self._on_cancel)

    # -- the action server's callbacks --------------------------------------------------------

    def _on_goal(self, request):
        point = request.target.point
        goal = TipGoal(self._new_goal_id(request.target.header.stamp), point.x, point.y,
                       point.z, request.target.header.frame_id)
        reason = self._node.goals.judge(goal, time.monotonic())
        if reason:
            self._node.reject(goal, reason)        # logged and on goal_status
            return GoalResponse.REJECT
        self._taking = (request, goal)
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle):
        request, goal = self._taking
        self._taking = None
        if handle.request is not request:     # rclpy calls this right after _on_goal
            self._node.get_logger().error('move_tip: an accepted goal without its request')
            return
        tracked = self._tracked[goal.goal_id] = _Tracked(goal.goal_id)
        tracked.handle, tracked.goal = handle, goal
        self._by_uuid[bytes(handle.goal_id.uuid)] = goal.goal_id
        handle.execute()

    def _on_cancel(self, handle):
        tracked = self._tracked.get(self._by_uuid.get(bytes(handle.goal_id.uuid)))
        goals = self._node.goals
        if tracked is None or tracked.ended.done() or \
                tracked.goal_id not in (goals.active, goals.waiting):
            return CancelResponse.REJECT      # ended, or already ending (its slides braking)
        self._node._apply(goals.cancel(time.monotonic()))
        return CancelResponse.ACCEPT

    async def _execute(self, handle):
        goal_id = self._by_uuid.get(bytes(handle.goal_id.uuid))
        tracked = self._tracked[goal_id]
        self._node.submit(tracked.goal)           # accepted: now it moves
        status = await tracked.ended
        del self._tracked[goal_id], self._by_uuid[bytes(handle.goal_id.uuid)]
        if status.state is SUCCEEDED:
            handle.succeed()
        elif status.state is CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return result_of(status)

    # -- from the node ------------------------------------------------------------------------

    def on_status(self, status):
        """Take a goal_status the executor made (every one passes here)."""
        tracked = self._tracked.get(status.goal_id)
        if tracked is None:
            return
        if status.state.terminal:
            if not tracked.ended.done():
                tracked.ended.set_result(status)
        elif status.state is EXECUTING:
            self._feedback(tracked, status)

    def tick(self):
        """Send the running goal's feedback when ``FEEDBACK_PERIOD`` has passed."""
        goals = self._node.goals
        if self._taking is not None:
            self._answer_lost()
        tracked = self._tracked.get(goals.active)
        if tracked is not None and time.monotonic() - tracked.last_feedback >= FEEDBACK_PERIOD:
            status = goals.progress()
            if status is not None:
                self._feedback(tracked, status)

    def _answer_lost(self):
        """
        Cancel a goal accepted here whose acceptance never reached its client.

        rclpy calls the accept callback right after the goal callback, unless sending the
        answer failed: the server had not yet discovered the client (rmw_fastrtps waits
        100 ms for it). The client sees no answer and sends again; the goal it never heard
        of never moved the slides (it executes only once accepted) and is dropped.
        """
        _, goal = self._taking
        self._taking = None
        self._node.reject(goal, 'the answer to its client could not be sent (the client is '
                                'not discovered yet); the goal is dropped')

    def _feedback(self, tracked, status):
        if tracked.handle is None or tracked.ended.done():
            return
        feedback = MoveTip.Feedback(goal_id=tracked.goal_id,
                                    phase=str(status.values.get('phase', '')),
                                    dither_cycle=int(status.values.get('dither_cycle', 0)),
                                    correction=int(status.values.get('iterations', 0)))
        tip = self._node.goals.model_tip()
        goal_x, goal_z = status.values['goal_x'], status.values['goal_z']
        if tip is not None:
            feedback.tip.x, feedback.tip.z = tip
            feedback.distance = math.hypot(tip[0] - goal_x, tip[1] - goal_z)
        else:
            feedback.tip.x = feedback.tip.z = feedback.distance = math.nan
        tracked.handle.publish_feedback(feedback)
        tracked.last_feedback = time.monotonic()

    def _new_goal_id(self, stamp):
        goal_id = goal_id_from_stamp(stamp.sec, stamp.nanosec)
        goals = self._node.goals
        if (stamp.sec == 0 and stamp.nanosec == 0) or goal_id in self._tracked or \
                goal_id in (goals.active, goals.waiting, goals.stopping):
            # No stamp, or one a goal still here carries: stamped on receipt, so ids are unique.
            now = self._node.get_clock().now().to_msg()
            goal_id = goal_id_from_stamp(now.sec, now.nanosec)
        return goal_id


def result_of(status):
    """Return the MoveTip result of a terminal GoalStatus."""
    values = status.values

    def number(key):
        value = values.get(key, math.nan)
        return float(value) if isinstance(value, (int, float)) else math.nan

    return MoveTip.Result(goal_id=status.goal_id, state=status.state.value,
                          reason=status.reason, q1=number('q1'), q2=number('q2'),
                          tip_error=number('tip_error'),
                          measured_error=number('measured_error'),
                          out_of_plane=number('out_of_plane'),
                          corrections=int(values.get('iterations', 0)))
