"""
Resolved-rate teleoperation (``tip_twist``) from a client process.

slide_sim, the driver and the trajectory node run as separate processes on a loopback hub; a
client here streams TwistStamped at 100 Hz and watches joint_states, goal_status and the
servo's diagnostics (:mod:`crossstrip_testing.twist_lab`). The tip is the model's, of the
measured joints (the ideal plant).
"""

import math

from crossstrip_testing import call, FAST_MOTION, values
from crossstrip_testing.processes import Hub
from crossstrip_testing.twist_lab import line_check, MODEL, START, tip_speeds, tips, TwistLab
import numpy as np
import pytest
from std_srvs.srv import Trigger

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

SLOW = {'profile_velocity': [0.004, 0.004], 'profile_acceleration': [0.5, 0.5],
        'profile_deceleration': [0.5, 0.5]}


@pytest.fixture(scope='module')
def shared_lab():
    """One lab for the module's tests: started once, made as new by each test (reset)."""
    with Hub() as hub:
        lab = TwistLab(hub, FAST_MOTION)
        try:
            yield lab
        finally:
            lab.close()


@pytest.fixture
def twist_lab(shared_lab):
    """Return a factory of the shared lab, reset: ready, the motion asked, the tip at START."""
    def make(motion=FAST_MOTION):
        return shared_lab.reset(motion)
    return make


def test_a_streamed_twist_moves_the_tip_along_its_line_then_brakes_to_a_hold(twist_lab):
    lab = twist_lab()
    for velocity in ((0.005, 0.0), (0.0, -0.002)):
        start = lab.joints[-1]
        start_tip = MODEL.tip(*start.position[:2])
        moving = lab.stream(*velocity, 1.0)
        assert len(moving) > 30                    # joint_states at 50 Hz
        stopped = lab.settle(0.6)
        lateral, along = line_check(tips(moving + stopped), start_tip, velocity)
        # Within 0.5 mm of the commanded line, at about the commanded speed.
        assert lateral <= 0.5e-3, (velocity, lateral)
        assert along == pytest.approx(math.hypot(*velocity) * 1.0, rel=0.25), velocity
        # The stream ended: the slides brake to a hold (and stay).
        assert 'stopped by timeout' in lab.states()
        last = stopped[-1]
        assert max(abs(v) for v in last.velocity[:2]) <= 1e-4
        assert abs(stopped[-1].position[0] - stopped[-10].position[0]) <= 1e-6
    assert lab.states()[0] == 'active'
    assert lab.refused_since_reset() == 0


def test_a_driver_late_by_more_than_the_horizon_refuses_no_set_point_of_the_stream(twist_lab):
    # The driver process stalls 80 ms mid-stream (a busy machine): the trajectories sent
    # meanwhile come later than their 0.05 s horizon. Stamped when planned, they had ended
    # and the driver refused them; stamped 0 it plays each from its receipt.
    import signal
    import time

    lab = twist_lab()
    lab.streaming = (0.002, 0.0, 'crossstrip_base', 0.0)
    assert lab.until(lambda: lab.joints and abs(lab.joints[-1].velocity[0]) +
                     abs(lab.joints[-1].velocity[1]) > 0.0, 5.0)
    for _ in range(3):
        lab.driver.send_signal(signal.SIGSTOP)
        time.sleep(0.08)            # duration: the stall, what the test is about
        lab.driver.send_signal(signal.SIGCONT)
        lab.until(lambda: False, 0.2)           # window: the stream goes on meanwhile
    lab.streaming = None
    lab.settle(0.5)
    assert lab.driver_state()[0] == 'ready'
    assert lab.refused_since_reset() == 0, lab.driver_state()[1].get('last_rejection')


def test_bad_commands_are_ignored_a_fast_one_clamped_and_the_tip_stops_at_a_limit(twist_lab):
    lab = twist_lab()
    # Bad commands: ignored (nothing moves), said on diagnostics.
    q = lab.rest_position()
    lab.stream(math.nan, 0.0, 0.3)
    lab.stream(-0.002, 0.0, 0.3, frame='world')
    after = lab.settle(0.3)[-1].position[:2]
    assert max(abs(a - b) for a, b in zip(q, after)) <= 1e-6
    # What the servo says after its state (idle, or how the last test's stream ended).
    said = [s.message.split(': ', 1)[-1] for s in lab.servo]
    assert 'ignored: a command is not finite: linear [nan, 0.0, 0.0], angular [0.0, '\
        '0.0, 0.0]' in said, said
    assert "ignored: frame 'world' is not 'crossstrip_base' (or empty)" in said, said
    # Too fast, with an angular part: clamped to servo_max_speed, the rest ignored.
    sent = len(lab.trajectory_msgs)
    clamped = lab.stream(0.05, 0.0, 0.6, angular_z=0.3)
    # Then released, as a joystick is: a zero twist holds the set-points while the slides,
    # trailing them, arrive. (Ended at speed, the timeout's brake cut a busy run's tail:
    # 6.24 mm gone for 6.58 sent.)
    lab.stream(0.0, 0.0, 0.4)
    said = [s.message.split(': ', 1)[1] for s in lab.servo if ': ' in s.message]
    assert 'clamped: 0.05 m/s is faster than servo_max_speed 0.01 m/s' in said, said
    assert 'only linear x and z move the tip: linear y and the angular components are ' \
        'ignored' in said, said
    # Where the slides went: the model tip of the measured joints at 10 mm/s past the start's
    # acceleration (before: judged by the set-points the servo itself sent). Their spread is
    # wide by nature: a busy machine delays the stream past servo_timeout and the slides brake
    # in its gaps (an upper quartile of 8.6 mm/s beside two busy processes), and after each
    # the drives catch up at up to 1.24 times the clamp (a 90th percentile of 11.9 mm/s idle).
    # So the median within 25 %, and never much faster; unclamped they go 1.9 times.
    speeds = tip_speeds(clamped)
    assert np.median(speeds[len(speeds) // 3:]) == pytest.approx(0.01, rel=0.25), speeds
    assert speeds.max() <= 1.5 * 0.01, speeds
    assert lab.states()[-1] == 'active'             # never limited on the way
    # The slides went where the set-points took them: the end of the last one, held by the
    # zero twist. Judged against what was sent, not the stream's 0.6 s of wall time: a busy
    # machine sends fewer set-points, and the slides go as far as those (a busy run measured
    # 4.1 mm for 6).
    rest = lab.rest_position(0.5)
    last = [msg for msg in lab.trajectory_msgs[sent:] if len(msg.points) == 2][-1]
    end = MODEL.tip(*last.points[-1].positions)
    start, stop = MODEL.tip(*q), MODEL.tip(*rest)
    commanded, gone = np.hypot(*(end - start)), np.hypot(*(stop - start))
    assert commanded > 0.002, commanded            # a third of the stream's 6 mm at least
    assert gone == pytest.approx(commanded, abs=2e-4), (gone, commanded)
    # Toward a joint limit: the tip slows and stops there; no fault, no refused command.
    lab.stream(0.0, -0.005, 1.5)                   # q1 runs to its upper limit, 4 mm
    held = lab.settle(0.3)
    assert held[-1].position[0] == pytest.approx(0.004, abs=5e-5)
    assert held[-1].position[0] <= 0.004 + 1e-6
    assert 'limited: q1 at its upper limit' in [s.message for s in lab.servo], lab.states()
    assert lab.driver_state()[0] == 'ready' and lab.refused_since_reset() == 0


def test_a_twist_preempts_a_goal_and_a_goal_ends_the_stream(twist_lab):
    lab = twist_lab(SLOW)
    goal = lab.client.send_goal(*(float(v) for v in MODEL.tip(-0.003, 0.045)))
    assert lab.until(lambda: lab.client.states(goal)[-1:] == ['executing'], 10.0)
    assert lab.until(lambda: lab.joints and max(abs(v) for v in lab.joints[-1].velocity[:2])
                     >= 0.9 * SLOW['profile_velocity'][0], 10.0)      # under way
    lab.stream(0.002, 0.0, 0.3)
    assert lab.until(lambda: lab.client.terminal(goal) is not None, 5.0)
    end = lab.client.terminal(goal)
    assert end.message == 'preempted' and values(end)['reason'] == 'preempted by tip_twist'
    # Streaming again, then a goal within the servo's timeout: it ends the stream.
    lab.streaming = (0.002, 0.0, 'crossstrip_base', 0.0)
    assert lab.until(lambda: lab.states()[-1] not in ('idle', 'stopped by timeout'), 5.0)
    lab.streaming = None                            # a twist after the goal would preempt it
    second = lab.client.send_goal(*(float(v) for v in MODEL.tip(*START)))
    assert lab.until(lambda: lab.client.terminal(second) is not None, 30.0)
    assert lab.client.terminal(second).message == 'succeeded', values(lab.client.terminal(second))
    assert f'idle: preempted by goal {second}' in [s.message for s in lab.servo]


def test_servoing_while_the_driver_is_halted_is_refused_with_its_reason(twist_lab):
    lab = twist_lab()
    assert call(lab, Trigger, 'crossstrip_driver/halt', Trigger.Request(), 30.0).success
    lab.wait_state('halted')
    q = lab.rest_position()
    assert lab.until(lambda: (lab.publish(0.002, 0.0) or True) and any(
        s.message.endswith('refused: driver not ready: halted; call enable or recover')
        for s in lab.servo), 10.0), [s.message for s in lab.servo]
    assert max(abs(a - b) for a, b in zip(q, lab.settle(0.3)[-1].position[:2])) <= 1e-6


def test_the_teleop_client_streams_a_velocity_and_drives_by_keys(twist_lab):
    import subprocess
    import sys
    import threading
    from crossstrip_testing.processes import environment

    lab = twist_lab()
    command = [sys.executable, '-m', 'crossstrip_ros.clients.teleop']
    start = lab.joints[-1]
    run = subprocess.Popen(command + ['--vx', '0.002', '--seconds', '1'],
                           env=environment(**lab.env),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert lab.until(lambda: run.poll() is not None, 30.0)
    out = run.stdout.read()
    assert run.returncode == 0, out + run.stderr.read()
    assert 'servo active' in out and 'servo stopped by timeout' in out
    lab.settle(0.3)
    moved = tips([lab.joints[-1]])[0] - MODEL.tip(*start.position[:2])
    assert moved[0] == pytest.approx(0.002, abs=0.0005) and abs(moved[1]) <= 0.0002
    # By keys from stdin: s sets -z, space stops (a zero twist holds), q quits.
    run = subprocess.Popen(command + ['--keys', '--speed', '0.002'],
                           env=environment(**lab.env),
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(run.stdout), daemon=True)
    reader.start()
    assert lab.until(lambda: any(line.startswith('keys:') for line in lines), 20.0), \
        run.stderr.read() if run.poll() is not None else 'no keys line'
    mark = len(lab.joints)
    run.stdin.write('s')
    run.stdin.flush()
    assert lab.until(lambda: 'tip velocity x 0, z -0.002 m/s\n' in lines, 5.0), lines
    lab.until(lambda: False, 1.0)                   # duration: a second by the key
    run.stdin.write(' q')
    run.stdin.flush()
    if not lab.until(lambda: run.poll() is not None, 15.0):
        run.kill()
        raise AssertionError(f'teleop --keys did not quit: {lines}')
    reader.join(5.0)
    assert run.returncode == 0, ''.join(lines) + run.stderr.read()
    lab.settle(0.3)
    states = lab.joints[mark:]
    path = tips(states)
    moved = path[-1] - path[0]
    # About a second at 2 mm/s along -z (and the servo_timeout's run-on), nothing along x.
    assert moved[1] == pytest.approx(-0.002, abs=0.0008) and abs(moved[0]) <= 0.0003, \
        (moved, lines, lab.states())


def test_the_teleop_client_refuses_bad_arguments():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, '-m', 'crossstrip_ros.clients.teleop', '--rate',
                           '0'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == 'teleop: --rate must be in (0, 1000] commands per second, ' \
                                  'got 0.0'


@pytest.mark.parametrize('closed_loop', [False, True])
def test_on_the_physical_robot_the_servo_says_what_it_corrects_by(rig, closed_loop):
    # In one process (the testbed's physical plant and tracker). How far the true tip goes
    # varies run to run with the friction's play (bench_servo.py: 0.07-1.16 of a 2 mm move
    # with the tracker, -0.23-0.27 with the model): what holds every run is what the servo
    # corrects by, said on diagnostics, and that nothing faults.
    from crossstrip_ros.demo.experiment import DEMO_PARAMETERS
    from crossstrip_testing import wait_terminal
    from crossstrip_testing.twist_lab import RigStream

    bench = rig('system', parameters=dict(DEMO_PARAMETERS, dither_enabled=False,
                                          closed_loop=closed_loop)).ready(30.0)
    streamer = RigStream(bench)
    end = wait_terminal(bench, bench.client.send_goal(*MODEL.tip(*START)), 60.0)
    assert end.message == 'succeeded', values(end)
    mark = bench.client.joint_state_count
    path = streamer.stream((0.002, 0.0), 1.0)
    assert len(path) > 5
    said = [values(s) for a in bench.client.diagnostics for s in a.status
            if s.name == 'crossstrip_trajectory: servo']
    assert said and said[0]['state'] == 'active'
    assert {s['feedback'] for s in said} == {'tip_measured' if closed_loop else 'model'}
    assert bench.client.driver_states[-1].message == 'ready'
    # And the motion: open loop, the model tip of the measured joints went the commanded 2 mm
    # along +x, on its line; closed loop, the true tip went along +x (how far the friction's
    # play lets it varies from run to run: bench_servo.py).
    if closed_loop:
        lateral, along = line_check(path, path[0], (1.0, 0.0))
        assert along >= 0.05e-3, (along, lateral)
    else:
        model = tips(bench.client.joint_states_since(mark))
        lateral, along = line_check(model, model[0], (1.0, 0.0))
        assert along == pytest.approx(0.002, rel=0.25) and lateral <= 0.2e-3, (along, lateral)
