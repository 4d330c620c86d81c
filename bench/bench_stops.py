"""
Every stop path, mid-motion at cruise speed: time to standstill and distance, against the ramp.

slide_sim with its motion dynamics, the driver and the trajectory node as separate processes
on a loopback hub, on the driver's defaults (10 mm/s, profile deceleration 0.1 m/s^2, quick
stop deceleration 0.5 m/s^2). For each path: the time from the request to standstill and the
distance q2 travelled after it, beside what its ramp alone takes (v / a, v^2 / 2a); the
target is the ramp plus 0.15 s at cruise speed, and no power stage cut under a moving slide.
The same paths as test/test_stops.py (which asserts the behaviour).
Run: make bench (or python bench/bench_stops.py [--quick],
after source install/setup.bash)
"""

import argparse
import signal
import time

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path; DDS isolated
from crossstrip_testing.processes import command, Hub  # noqa: E402
from crossstrip_testing.stop_lab import allowed, CRUISE, LATENCY, \
    PROFILE_DECELERATION, QUICK_STOP_DECELERATION, StopLab  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, Table, verdict  # noqa: E402


def _trigger(name):
    from std_srvs.srv import Trigger
    return lambda lab: lab.call(Trigger, name, Trigger.Request())


def _enable_false(lab):
    from std_srvs.srv import SetBool
    lab.call(SetBool, 'crossstrip_driver/enable', SetBool.Request(data=False))


def _empty_trajectory(lab):
    from trajectory_msgs.msg import JointTrajectory
    lab.client.joint_trajectory.publish(JointTrajectory(joint_names=['q1', 'q2']))


def _transition(transition):
    return lambda lab: lab.transition(transition)


def _fault_q1(lab):
    command(lab.sim, 'fault 1 0x2310')


def _signal(signum):
    def send(lab):
        lab.driver.send_signal(signum)
    return send


def _after_recover(lab):
    from std_srvs.srv import Trigger
    lab.call(Trigger, 'crossstrip_driver/recover', Trigger.Request())


def _after_enable(lab):
    from std_srvs.srv import SetBool
    lab.call(SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True))


def _after_activate(lab):
    _transition('TRANSITION_ACTIVATE')(lab)


def _restart(lab):
    lab.start_driver()
    lab.client.driver_states.clear()


# (stop path, its ramp's deceleration, request, what brings the driver back after it,
#  whether it is a tip goal's cancel)
PATHS = [
    ('cancel of a tip goal', PROFILE_DECELERATION, _trigger('crossstrip_trajectory/cancel'),
     None, True),
    ('empty joint_trajectory', PROFILE_DECELERATION, _empty_trajectory, None, False),
    ('halt', QUICK_STOP_DECELERATION, _trigger('crossstrip_driver/halt'), _after_recover,
     False),
    ('enable false', QUICK_STOP_DECELERATION, _enable_false, _after_enable, False),
    ('lifecycle deactivate', QUICK_STOP_DECELERATION, _transition('TRANSITION_DEACTIVATE'),
     _after_activate, False),
    ('fault on the other axis (q1)', QUICK_STOP_DECELERATION, _fault_q1, _after_recover, False),
    ('SIGTERM', QUICK_STOP_DECELERATION, _signal(signal.SIGTERM), _restart, False),
    ('SIGINT', QUICK_STOP_DECELERATION, _signal(signal.SIGINT), _restart, False),
]
QUICK_PATHS = ('cancel of a tip goal', 'halt')     # --quick: a ramp of each kind


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_quick_option(parser)
    quick = parser.parse_args().quick
    table = Table('stop path (mid-move at 10 mm/s)', 'ramp',
                  'request to standstill (signals: to the exit)', 'ramp time',
                  'distance after the request', 'ramp distance', 'target (ramp + 0.15 s)',
                  'power cuts')
    paths = [path for path in PATHS if path[0] in QUICK_PATHS] if quick else PATHS
    with Hub() as hub:
        lab = StopLab(hub)
        try:
            lab.ready()
            for name, deceleration, request, after, goal in paths:
                lab.ready()
                lab.at_rest()
                cuts_before = len(lab.power_cuts())
                lab.cruise_q2(goal=goal)
                before = lab.joints()[0]
                requested = time.time()
                request(lab)
                if after is _restart:
                    # The driver publishes nothing while it stops: the time is to its exit,
                    # the distance from where it says the slides came to rest.
                    lab.driver.wait(20.0)
                    seconds = time.time() - requested
                    stopped = lab.stopped_at() or [float('nan')] * 2
                    distance = abs(stopped[1] - before[1])
                else:
                    lab.at_rest()
                    seconds, distance = lab.standstill_after(requested, before)
                cuts = len(lab.power_cuts()) - cuts_before
                ramp = 'profile deceleration' if deceleration == PROFILE_DECELERATION \
                    else 'quick stop'
                ok = distance <= allowed(deceleration) and cuts == 0 and (
                    after is _restart or seconds <= CRUISE / deceleration + LATENCY + 0.1)
                table.add(name, f'{ramp} {deceleration} m/s²', f'{seconds * 1e3:.0f} ms',
                          f'{CRUISE / deceleration * 1e3:.0f} ms', f'{distance * 1e3:.3f} mm',
                          f'{CRUISE ** 2 / (2 * deceleration) * 1e3:.3f} mm',
                          f'{allowed(deceleration) * 1e3:.2f} mm: {verdict(ok)}', cuts)
                if after is not None:
                    after(lab)
        finally:
            lab.close()
    table.show()


if __name__ == '__main__':
    main()
