"""
A lab to stop the slides in, every part a process of its own.

slide_sim with its motion dynamics, the driver and the trajectory node as separate processes
on a loopback hub, and a client node here.

slide_sim logs every power stage cut under a moving slide; the lab keeps its log, so a test or
a benchmark can say there was none. Shared by ``test/test_stops.py`` and
``bench/bench_stops.py``.
"""

import re
import sys
import threading
import time

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing.client_lab import ClientLab
from crossstrip_testing.processes import driver_on_hub, ros_args, start_node, \
    start_slide_sim
from crossstrip_testing.rig import call, values

MODEL = CrossStripModel()
CRUISE = 0.01                       # m/s, the driver's default profile velocity
PROFILE_DECELERATION = 0.1          # m/s^2, its default profile deceleration
QUICK_STOP_DECELERATION = 0.5       # m/s^2, its default quick stop deceleration
LATENCY = 0.15                      # s of cruise allowed between a request and the ramp
# m: the braking after the last joint state at cruise speed may exceed its ramp's distance by
# this (a joint state's position is its latest TPDO's, up to 5 ms old; 100 Hz between them).
RAMP_SLACK = 0.15e-3
STATE_PERIOD = 0.01                 # s between joint states: the driver's state_rate, 100 Hz
TRAJECTORY = {'goal_timeout': 30.0}


def allowed(deceleration, speed=CRUISE):
    """Return the braking distance on a ramp plus LATENCY at cruise speed (m)."""
    return speed * speed / (2.0 * deceleration) + LATENCY * speed


class StopLab(ClientLab):
    """slide_sim (its log kept), driver and trajectory processes, and a client here."""

    def __init__(self, hub, eds=None, ros_home=None, domain=None):
        self.hub, self.eds = hub, eds
        # A lab of its own on the ROS graph: another lab's driver has the same names.
        self.env = {'ROS_HOME': str(ros_home)} if ros_home else {}
        if domain is not None:
            self.env['ROS_DOMAIN_ID'] = str(domain)
        self.sim = start_slide_sim(hub.url, *(['--eds', eds] if eds else []), commands=True)
        self.sim_log = []
        threading.Thread(target=self._read_sim_log, daemon=True).start()
        super().__init__('stop_client', domain)
        self.trajectory = None
        self.start_trajectory()
        self.driver = None
        self._cruise_mark, self._steady = 0, True
        self.start_driver()

    def start_trajectory(self):
        """Start a trajectory node (again, after a test stopped it); return its process."""
        self.trajectory = start_node('trajectory', *ros_args(TRAJECTORY), stderr=None,
                                     env=self.env)
        return self.trajectory

    def _read_sim_log(self):
        for line in self.sim.stderr:
            self.sim_log.append(line.rstrip())

    def start_driver(self):
        """Start a driver; its log goes on to stderr and is kept in ``driver_log``."""
        # The driver's own supervision values: the stops are judged with what a lab runs.
        extra = {'eds_files': [self.eds, self.eds]} if self.eds else {}
        self.driver = driver_on_hub(self.hub.url, *ros_args(extra), env=self.env)
        self.driver_log = []
        threading.Thread(target=self._read_driver_log, args=(self.driver, self.driver_log),
                         daemon=True).start()
        return self.driver

    @staticmethod
    def _read_driver_log(driver, log):
        for line in driver.stderr:
            log.append(line.rstrip())
            sys.stderr.write(line)

    def stopped_at(self):
        """Return the joints (m) the driver's last line says it stopped at, or None."""
        for line in reversed(self.driver_log):
            found = re.search(r'stopped: .*\(q1 (\S+) m, q2 (\S+) m\)', line)
            if found:
                return [float(found.group(1)), float(found.group(2))]
        return None

    def power_cuts(self):
        self.until(lambda: False, 0.2)       # window: the log line of a late cut, if any
        return [line for line in self.sim_log if 'power stage cut' in line]

    def state(self):
        states = self.client.driver_states
        return states[-1].message if states else None

    def ready(self):
        assert self.until(lambda: self.state() == 'ready', 60.0), self.state()
        assert self.until(lambda: len(self.client.joint_states) > 0)
        return self

    def call(self, service_type, name, request, timeout=30.0):
        """Return a service's answer, asserting that it came within ``timeout``."""
        return call(self, service_type, name, request, timeout)

    def transition(self, name):
        """Ask the driver for the lifecycle transition named as a Transition constant."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        return self.call(ChangeState, 'crossstrip_driver/change_state', ChangeState.Request(
            transition=Transition(id=getattr(Transition, name))))

    def joints(self):
        latest = self.client.joint_states[-1]
        return list(latest.position), list(latest.velocity)

    def cruise_q2(self, goal=False):
        """Start a long q2 move (15 mm) and return once it cruises: (target, goal id or None)."""
        q, _ = self.joints()
        target = 0.020 if q[1] > 0.035 else 0.050
        goal_id = None
        # The joint states of the move from here on; a joint move cruises at a steady speed
        # (a goal's straight path does not: its q2 speed follows the path's timing).
        self.mark_cruise(steady=not goal)
        if goal:
            if abs(q[0]) < 0.001:
                # Straight, the tip does not depend on q2: bend it first.
                self.client.send_joints(['q1'], [0.002])
                assert self.until(lambda: abs(self.joints()[0][0] - 0.002) < 1e-6, 10.0)
                q = self.at_rest()
            goal_id = self.accepted_goal(*MODEL.tip(q[0], target))
        else:
            self.client.send_joints(['q2'], [target])
        assert self.until(lambda: abs(self.joints()[1][1]) >= 0.95 * CRUISE, 10.0), \
            'the slide never reached its cruise speed'
        return target, goal_id

    def mark_cruise(self, steady=True):
        """Mark the joint states from here on: a move to cruise speed (steady or not), its stop."""
        self._cruise_mark = self.client.joint_state_count
        self._steady = steady

    def braking_distance(self):
        """
        Return q2's distance from the last joint state at cruise speed to its rest (m).

        By positions (speed = step between joint states / their stamps' interval), not the
        driver's velocity estimate (which spans 20 ms): the distance the ramp itself took,
        whatever the latency before it. The ramp began somewhere in the gap after the last
        joint state at cruise; RAMP_SLACK covers a gap of one state period, and a longer one
        (a driver cycle late on a busy machine: 0.356 mm "braked" on a 0.1 mm ramp) is credited
        at cruise speed beyond that period, so a late sample is not taken for braking while
        a stop on the profile ramp (0.5 mm) still fails on an idle machine.
        """
        states = self.client.joint_states_since(self._cruise_mark)
        stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states]
        positions = [s.position[1] for s in states]
        cruising = [i for i in range(1, len(states)) if stamps[i] > stamps[i - 1] and
                    abs(positions[i] - positions[i - 1]) / (stamps[i] - stamps[i - 1]) >=
                    0.9 * CRUISE]
        assert cruising, 'no joint state at cruise speed since the mark'
        last = cruising[-1]
        gap = stamps[last + 1] - stamps[last] if last + 1 < len(states) else 0.0
        return max(0.0, abs(positions[-1] - positions[last]) -
                   CRUISE * max(0.0, gap - STATE_PERIOD))

    def accepted_goal(self, x, z, timeout=20.0):
        """Send a tip goal until the trajectory node takes it (it may not know the driver yet)."""
        deadline = time.monotonic() + timeout
        assert self.until(lambda: self.client.goals.get_subscription_count() > 0, timeout), \
            'no trajectory node subscribes tip_goal'
        while True:
            goal = self.client.send_goal(x, z)
            if not self.until(lambda: self.client.states(goal), 5.0):
                assert time.monotonic() < deadline, 'no goal_status'
                continue                       # published before the match completed
            first = self.client.history(goal)[0]
            if first.message != 'rejected':
                return goal
            reason = values(first)['reason']
            assert reason.startswith(('driver not ready', 'no current joint states')) and \
                time.monotonic() < deadline, reason
            self.until(lambda: False, 0.3)          # backoff: before the goal again

    def standstill_after(self, request_time, before):
        """
        Return (seconds from the request to standstill, distance travelled on q2 (m)).

        By the joint states' stamps (the driver's clock, the same as ``time.time()``): the
        first joint state after the request from which on both slides stay at rest.
        """
        states = [(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg)
                  for msg in self.client.joint_states]
        states = [(t, msg) for t, msg in states if t >= request_time]
        moving = [i for i, (_, msg) in enumerate(states)
                  if max(abs(v) for v in msg.velocity) >= 1e-4]
        first_still = moving[-1] + 1 if moving else 0
        stamp, msg = states[min(first_still, len(states) - 1)]
        return stamp - request_time, abs(states[-1][1].position[1] - before[1])

    def at_rest(self, timeout=10.0):
        """Wait until ten joint states in a row show both slides at rest; return where."""
        def still():
            recent = list(self.client.joint_states)[-10:]
            return len(recent) == 10 and all(
                max(abs(v) for v in msg.velocity) < 1e-5 for msg in recent) and \
                max(abs(a - b) for a, b in zip(recent[0].position, recent[-1].position)) < 2e-6
        assert self.until(still, timeout), 'the slides did not come to rest'
        return self.joints()[0]

    def check_stop(self, before, target, deceleration):
        """
        Assert that q2 stopped on the ramp of ``deceleration``, short of the old target.

        On its ramp: from the request on, no further than the ramp's distance plus LATENCY at
        cruise speed; and, after a steady cruise (a joint move), once braking began no further
        than that ramp's distance (0.1 mm on the quick stop ramp, 0.5 mm on the profile
        deceleration at 10 mm/s), so a quick stop that braked on the profile ramp fails.
        """
        after = self.at_rest()
        travelled = abs(after[1] - before[1])
        assert travelled <= allowed(deceleration), (travelled, allowed(deceleration))
        if self._steady:
            ramp = CRUISE * CRUISE / (2.0 * deceleration)
            braked = self.braking_distance()
            assert braked <= ramp + RAMP_SLACK, (
                f'braked {braked * 1e3:.3f} mm, the ramp of {deceleration} m/s^2 takes '
                f'{ramp * 1e3:.3f} mm')
        assert abs(after[1] - target) > 0.010          # nowhere near the old target
        return after

    def next_move_succeeds(self):
        q, _ = self.joints()
        target = q[1] + (0.002 if q[1] < 0.040 else -0.002)
        self.client.send_joints(['q2'], [target])
        assert self.until(lambda: abs(self.joints()[0][1] - target) < 1e-6, 10.0), \
            (self.joints(), target, self.client.bus_status())

    def axis_states(self):
        states = {}
        for array in reversed(self.client.diagnostics):
            for status in array.status:
                joint = status.name.rpartition(' ')[2]
                if joint in ('q1', 'q2') and joint not in states:
                    states[joint] = values(status)
            if len(states) == 2:
                return states
        return states

    def processes(self):
        return [self.sim, self.trajectory, self.driver]
