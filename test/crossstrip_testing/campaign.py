"""
The fault campaign: each simulated fault injected while a goal executes on the testbed.

For every kind: how long until the driver reports the fault, both axes halted, the goal aborted
with a reason, ERROR on diagnostics, new goals rejected, and after the cause is removed and
``recover`` called, the next goal succeeding. Used by test_fault_campaign.py (one test per row)
and by bench/bench_faults.py (the table in doc/faults-and-load.md).
"""

from collections import namedtuple
from dataclasses import dataclass

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing.rig import call, values, wait_terminal
from diagnostic_msgs.msg import DiagnosticStatus
from std_srvs.srv import Trigger

MODEL = CrossStripModel()


def _emcy(index, code):
    def inject(rig):
        rig.inject(index, lambda drive, now: drive.inject_fault(code, now))
    return inject, lambda rig: None


def _switch(index, name):
    return (lambda rig: rig.set_fault(index, name, True),
            lambda rig: rig.set_fault(index, name, False))


def _boot(refuse):
    def act(rig):
        def power_cycle(drive, now):
            drive.faults.refuse_boot = refuse
            drive.power_cycle(now)
        rig.inject(1, power_cycle)
    return act


def _sdo_timeout(rig):
    # The drive restarts and then answers no SDO: the master must notice the restart and,
    # on recover, report the SDO timeout instead of enabling a drive it could not configure.
    def deafen(drive, now):
        drive.faults.dropped_sdo_answers = 10 ** 6
        drive.power_cycle(now)
    rig.inject(0, deafen)


def _sdo_fixed(rig):
    rig.set_fault(0, 'dropped_sdo_answers', 0)


def _bus_gone(rig):
    rig.master.network.bus.shutdown()


# kind: (inject, clear, what the fault reason starts with, recovers on the first recover)
KINDS = {
    'EMCY fault q1': (*_emcy(0, 0x2310), 'q1: drive reported EMCY 0x2310 continuous '
                      'over-current', True),
    'EMCY fault q2': (*_emcy(1, 0x4310), 'q2: drive reported EMCY 0x4310 excess temperature',
                      True),
    'heartbeat loss': (*_switch(0, 'silent_heartbeat'), 'q1: heartbeat lost', True),
    'stale feedback': (*_switch(1, 'frozen_feedback'), 'q2: feedback stale', True),
    # q2 stalls: its 10 mm approach outlasts the following error window (2 mm) even when the
    # stall comes late in it on a busy machine (q1's 3 mm may be nearly done by then).
    'following error': (*_switch(1, 'stalled'), 'q2: drive reported EMCY 0x8611 following '
                        'error', True),
    'boot failure': (_boot(True), _boot(False), 'q2: ', True),
    'SDO timeout': (_sdo_timeout, _sdo_fixed, 'q1: the drive left NMT operational: booting',
                    False),
    'CAN interface gone': (_bus_gone, lambda rig: None, 'the CAN interface virtual:', True),
}


# Kinds in which a drive restarts (its incremental encoder loses the reference).
RESTARTS = ('boot failure', 'SDO timeout')


@dataclass
class Row:
    """What one fault did, measured."""

    kind: str
    detect: float          # s from injection to the driver's fault
    onset: float           # s from the fault's onset on the bus (its first sign) to the trip
    timeout: float         # s the supervision waits for this kind (0: it trips on a frame)
    halted: float          # s from injection to both slides at rest, not enabled
    aborted: str           # the goal's abort reason
    rejected: str          # the next goal's rejection reason
    recovered: float       # s from the recover call to the next goal's success
    fault: str             # the driver's fault text


def _last(rig, can_ids, before):
    """Return the bus timestamp of the last frame of ``can_ids`` stamped before ``before``."""
    return max(stamp for can_id in can_ids for stamp, _ in rig.recorder.stamped(can_id)
               if stamp < before)


def _first(rig, can_id, heard_before, data=None):
    """
    Return the bus timestamp of the first frame of ``can_id`` (with ``data``) heard since.

    Since the injection: after the ``heard_before[can_id]`` frames the recorder had by then. By
    arrival, not by stamp: a drive stamps a frame with the tick it goes out on, and a host
    catching up on a busy machine sends the injected fault's frame on a tick from before the
    injection -- by tens of milliseconds.
    """
    frames = rig.recorder.stamped(can_id)[heard_before.get(can_id, 0):]
    return min(stamp for stamp, payload in frames if data is None or payload.startswith(data))


# The moment of an injection: its time on the drives' clock, and how many frames of each id
# the recorder had heard by then.
Injected = namedtuple('Injected', 'time heard')
FIRST_SIGN_IDS = (0x81, 0x82, 0x701)

# kind: (where on the bus the fault shows first (rig, Injected, trip time), the supervision
# timeout that applies)
ONSETS = {
    'EMCY fault q1': (lambda rig, t0, t1: _first(rig, 0x81, t0.heard, b'\x10\x23'), lambda c: 0.0),
    'EMCY fault q2': (lambda rig, t0, t1: _first(rig, 0x82, t0.heard, b'\x10\x43'), lambda c: 0.0),
    'heartbeat loss': (lambda rig, t0, t1: _last(rig, [0x701], t1),
                       lambda c: c.heartbeat_timeout),
    'stale feedback': (lambda rig, t0, t1: _last(rig, [0x182], t1), lambda c: c.stale_timeout),
    'following error': (lambda rig, t0, t1: _first(rig, 0x82, t0.heard, b'\x11\x86'),
                        lambda c: 0.0),
    'boot failure': (lambda rig, t0, t1: _last(rig, [0x182, 0x702], t1),
                     lambda c: min(c.stale_timeout, c.heartbeat_timeout)),
    'SDO timeout': (lambda rig, t0, t1: _first(rig, 0x701, t0.heard, b'\x00'), lambda c: 0.0),
    'CAN interface gone': (lambda rig, t0, t1: t0.time, lambda c: c.heartbeat_timeout),
}


def _goal(rig, q1, q2):
    return rig.client.send_goal(*MODEL.tip(q1, q2))


def run_row(rig, kind):
    """Inject one fault kind while a goal executes; return its Row (asserts the behaviour)."""
    inject, clear, text, first_recover_works = KINDS[kind]
    client, master = rig.client, rig.master
    goal = _goal(rig, 0.003, 0.045)

    def executing():
        return any(s.message == 'executing' and values(s).get('dither_cycle') == '0'
                   for s in client.history(goal))

    assert rig.until(executing, 5.0)
    if kind != 'following error':       # a stall shows only on a move longer than the window
        assert rig.until(lambda: any(abs(d.velocity_actual) > 0 for d in rig.drives), 2.0)
    heard = {can_id: len(rig.recorder.stamped(can_id)) for can_id in FIRST_SIGN_IDS}
    start = rig.simulation.now()
    inject(rig)
    assert rig.until(lambda: master.state is DriverState.FAULT, 3.0), master.reason
    detect = master.tripped_at - start
    assert master.fault.startswith(text), master.fault
    where, timeout = ONSETS[kind]

    def first_sign():
        # The recorder hears the bus on a thread of its own: on a busy machine it may have the
        # fault's first frame only after the master has tripped on it.
        try:
            return where(rig, Injected(start, heard), master.tripped_at)
        except ValueError:
            return None

    assert rig.until(lambda: first_sign() is not None, 3.0), \
        f"the fault's first sign on the bus never reached the recorder ({kind})"
    onset = master.tripped_at - first_sign()
    timeout = timeout(master.config)

    def halted():
        return all(drive.state is not State.OPERATION_ENABLED and drive.velocity_actual == 0.0
                   for drive in rig.drives)

    assert rig.until(halted, 3.0)
    halted_after = rig.simulation.now() - start
    aborted = wait_terminal(rig, goal, 5.0)
    assert aborted.message == 'aborted'
    reason = values(aborted)['reason']
    assert reason.startswith(f'driver not ready: fault: {text}'), reason
    assert rig.until(lambda: any(
        status.level == DiagnosticStatus.ERROR and status.message == master.reason
        for array in client.diagnostics for status in array.status), 2.0)
    rejected = wait_terminal(rig, _goal(rig, 0.001, 0.03), 5.0)
    assert rejected.message == 'rejected'
    rejection = values(rejected)['reason']
    assert rejection.startswith(f'driver not ready: fault: {text}'), rejection
    if not first_recover_works:
        # recover answers when it is over: here with why it failed.
        answer = call(rig, Trigger, 'crossstrip_driver/recover', Trigger.Request())
        assert not answer.success and 'does not answer SDO' in answer.message, answer.message
        assert master.state is DriverState.FAULT
    fault = master.fault
    if kind == 'CAN interface gone':
        # Our heartbeat went with the interface: the drives stop and fault on their own.
        assert rig.until(lambda: all(d.state is State.FAULT for d in rig.drives), 3.0)
    clear(rig)
    recovered_at = rig.simulation.now()
    answer = call(rig, Trigger, 'crossstrip_driver/recover', Trigger.Request())
    if kind in RESTARTS:
        # The drive restarted: its reference is lost, and homing on the current position
        # waits for a deliberate home.
        assert not answer.success and 'not homed (q' in answer.message, answer.message
        answer = call(rig, Trigger, 'crossstrip_driver/home', Trigger.Request())
    assert answer.success, answer.message
    assert master.state is DriverState.READY, master.reason
    assert rig.until(lambda: rig.testbed.trajectory.goals.driver_ready, 2.0)
    done = wait_terminal(rig, _goal(rig, -0.002, 0.03), 15.0)
    assert done.message == 'succeeded', values(done)
    return Row(kind, detect, onset, timeout, halted_after, reason, rejection,
               rig.simulation.now() - recovered_at, fault)
