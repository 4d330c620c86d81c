"""
Resolved-rate teleoperation (tip_twist) through the stack as processes (issue 23).

slide_sim, the driver and the trajectory node run as separate processes on a loopback hub; a
client streams TwistStamped at 100 Hz (:mod:`crossstrip_testing.twist_lab`). Measured:

- the command-to-set-point latency: from a twist's publication to the joint_trajectory it
  becomes, as a subscriber beside the driver receives it (the driver sends the set-point in its
  next control cycle, 1 / state_rate after at most);
- on the ideal plant (the model tip of the measured joints), for 2 and 5 mm/s in x and z: the
  tip's largest distance from the commanded line and its speed over the stream's steady part;
- the drift of the tip while a zero twist holds it;
- the stop: how far the tip goes after the last twist, and how long until it is at rest;
- on the testbed's physical robot (friction hysteresis, a stiffer robot than the model): the
  true tip's distance from the commanded line and how far it went of what was commanded, with
  the nominal model's Jacobian and (``--calibrated``) with the model calibrated on this plant
  (fitted here, without ROS, from poses taken as goals: what ``calibrate`` does on the robot).

Run: python bench/bench_servo.py [--quick] [--calibrated]
(after source install/setup.bash: the interfaces)
"""

import argparse
import itertools
import os
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.demo.experiment import DEMO_PARAMETERS  # noqa: E402
from crossstrip_testing import FAST_MOTION, Rig, values, wait_terminal  # noqa: E402
from crossstrip_testing.processes import Hub  # noqa: E402
from crossstrip_testing.twist_lab import line_check, MODEL, RigStream, \
    seconds, START, tips, TwistLab  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, quiet_logs, report, Table, \
    verdict  # noqa: E402
import numpy as np  # noqa: E402

# (vx, vz) m/s, how long each is streamed and from which joints: within the workspace and
# its limits all the way (along -z q1 runs to its upper limit).
Z_START = (0.001, 0.022)
CASES = [((0.002, 0.0), 1.0, START), ((0.005, 0.0), 1.0, START),
         ((0.0, -0.002), 1.0, Z_START), ((0.0, -0.005), 1.0, Z_START)]


def _stamps(states):
    return np.array([seconds(s.header.stamp) for s in states])


def tracking(lab, velocity, duration, start):
    """Return (off the line m, measured speed m/s) of a twist streamed from ``start``."""
    lab.go(start)
    start = lab.joints[-1]
    moving = lab.stream(*velocity, duration)
    lab.settle(0.4)
    off, _ = line_check(tips(moving), MODEL.tip(*start.position[:2]), velocity)
    stamps, path = _stamps(moving), tips(moving)
    steady = stamps >= stamps[0] + 0.25             # past the start's acceleration and lag
    unit = np.array(velocity) / np.hypot(*velocity)
    # The slope of the distance along the line against the stamps, by least squares: single
    # joint states are late or early by a feedback period.
    speed = np.polyfit(stamps[steady] - stamps[0], (path[steady] - path[0]) @ unit, 1)[0]
    return off, float(speed)


def latency(lab, seconds):
    """Return the latencies (s) from each twist of a stream to its joint_trajectory."""
    lab.go(START)
    sent, came = len(lab.sent), len(lab.trajectories)
    lab.stream(0.001, 0.0, seconds)
    lab.settle(0.3)
    published, received = np.array(lab.sent[sent:]), np.array(lab.trajectories[came:])
    # Each twist becomes one trajectory (and the stop one more): pair each trajectory with
    # the last twist published before it.
    index = np.searchsorted(published, received) - 1
    ok = index >= 0
    return received[ok] - published[index[ok]]


def hold_and_stop(lab, hold):
    """Return (drift m under a zero twist, stop distance m, time to rest s) after 5 mm/s."""
    lab.go(START)
    lab.stream(0.005, 0.0, 0.4)
    lab.streaming = (0.0, 0.0, 'crossstrip_base', 0.0)
    lab.until(lambda: False, 0.3)                   # duration: braked to the zero twist
    mark = len(lab.joints)
    lab.until(lambda: False, hold)                  # duration: the hold measured
    held = tips(lab.joints[mark:])
    drift = float(np.hypot(*(held - held[0]).T).max())
    lab.streaming = (0.005, 0.0, 'crossstrip_base', 0.0)
    lab.until(lambda: False, 0.5)                   # duration: the settling measured
    lab.streaming = None
    last = lab.joints[-1]              # the joints as the last twist went out
    after = lab.settle(1.0)
    start = tips([last])[0]
    rest = [s for s in after if max(abs(v) for v in s.velocity[:2]) <= 1e-4]
    at_rest = seconds(rest[0].header.stamp) - seconds(last.header.stamp) if rest \
        else float('nan')
    return drift, float(np.hypot(*(tips(after)[-1] - start))), at_rest


def calibrated_model():
    """Return the parameters (name -> value) calibrated on the testbed's plant, as goals."""
    from crossstrip_ros.measured.calibration import select
    from crossstrip_testing.calibration_lab import PLANTS, take_poses

    selection = select(take_poses(PLANTS['testbed']))
    return {name: selection.calibration.values[name] for name in selection.fit}


def testbed_rows(cases, closed_loop, trials, model=None):
    """Yield (velocity, true tip off the line m, [gone / commanded]) on the physical plant."""
    rig = Rig(f'servo-{uuid.uuid4().hex[:8]}', 'system', parameters=dict(
        DEMO_PARAMETERS, dither_enabled=False, closed_loop=closed_loop, **(model or {})),
        fast_supervision=False)
    try:
        rig.ready(30.0)
        streamer = RigStream(rig)
        for velocity, duration, start in cases:
            offs, shares = [], []
            for _ in range(trials):             # the friction's play: each run its own
                end = wait_terminal(rig, rig.client.send_goal(*MODEL.tip(*start)), 60.0)
                # A start: in closed loop a goal may end a little outside the tolerance.
                reason = values(end)['reason']
                assert end.message == 'succeeded' or reason.startswith('no convergence'), \
                    reason
                path = streamer.stream(velocity, duration)
                off, gone = line_check(path, path[0], velocity)
                offs.append(off)
                shares.append(gone / (np.hypot(*velocity) * duration))
            yield velocity, max(offs), shares
    finally:
        rig.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_quick_option(parser)
    parser.add_argument('--calibrated', action='store_true',
                        help="the physical robot's rows also with the model calibrated on it")
    args = parser.parse_args()
    quiet_logs()
    cases = CASES[:1] if args.quick else CASES
    with Hub() as hub:
        lab = TwistLab(hub, FAST_MOTION)
        try:
            lab.wait_state('ready')
            lags = latency(lab, 1.0 if args.quick else 3.0)
            median, p99 = np.median(lags), np.percentile(lags, 99)
            report(f'command to set-point (twist to joint_trajectory): median '
                   f'{median * 1e3:.1f} ms, p99 {p99 * 1e3:.1f} ms over {len(lags)} commands',
                   'median <= 10 ms, p99 <= 30 ms', median <= 0.010 and p99 <= 0.030)
            table = Table('twist', 'tip off the line (max)', 'speed measured', 'of commanded',
                          'target: within 0.5 mm, speed within 10 %')
            for velocity, duration, start in cases:
                off, speed = tracking(lab, velocity, duration, start)
                commanded = float(np.hypot(*velocity))
                axis = 'x' if velocity[0] else 'z'
                table.add(f'{commanded * 1e3:.0f} mm/s along {"+" if sum(velocity) > 0 else "-"}'
                          f'{axis}', f'{off * 1e3:.3f} mm', f'{speed * 1e3:.2f} mm/s',
                          f'{speed / commanded:.2f}',
                          verdict(off <= 0.5e-3 and abs(speed / commanded - 1.0) <= 0.1))
            table.show()
            drift, stop, at_rest = hold_and_stop(lab, 0.5 if args.quick else 2.0)
            report(f'zero twist: the tip drifts {drift * 1e6:.1f} um while held', '<= 10 um',
                   drift <= 10e-6)
            report(f'stream ended at 5 mm/s: the tip goes {stop * 1e3:.2f} mm more, at rest '
                   f'{at_rest:.2f} s after the last twist', '<= 1 mm (5 mm/s over the 0.05 s '
                   "horizon, the drives' and the joint states' lag, the braking)", stop <= 1e-3)
        finally:
            lab.close()
    trials = 1 if args.quick else 5
    table = Table('twist for 1 s (physical robot)', 'model', 'feedback',
                  'true tip off the line (max)', f'gone / commanded: mean of {trials}',
                  'range', 'target (closed loop): within 0.5 mm, mean 0.8-1.2')
    models = [('nominal', None)] + ([('calibrated', calibrated_model())] if args.calibrated
                                    else [])
    for (name, model), closed_loop in itertools.product(models, (False, True)):
        for velocity, off, shares in testbed_rows(cases[:1] if args.quick else
                                                  [CASES[0], CASES[2]], closed_loop, trials,
                                                  model):
            commanded = float(np.hypot(*velocity))
            axis = 'x' if velocity[0] else 'z'
            mean = float(np.mean(shares))
            table.add(f'{commanded * 1e3:.0f} mm/s along '
                      f'{"+" if sum(velocity) > 0 else "-"}{axis}', name,
                      'tip_measured' if closed_loop else 'model', f'{off * 1e3:.3f} mm',
                      f'{mean:.2f}', f'{min(shares):.2f}-{max(shares):.2f}',
                      verdict(off <= 0.5e-3 and 0.8 <= mean <= 1.2)
                      if closed_loop else '(baseline)')
    print()
    table.show()


if __name__ == '__main__':
    main()
