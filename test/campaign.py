"""
The fault campaign: each simulated fault injected while a goal executes on the testbed.

For every kind: how long until the driver reports the fault, both axes halted, the goal aborted
with a reason, ERROR on diagnostics, new goals rejected, and after the cause is removed and
``recover`` called, the next goal succeeding. Used by test_fault_campaign.py (one test per row)
and by bench/bench_faults.py (the table in the README).
"""

from dataclasses import dataclass
import time

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.kinematics import CrossStripModel
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from std_srvs.srv import Trigger

MODEL = CrossStripModel()


def _emcy(index, code):
    def inject(testbed):
        with testbed.host.locked():
            testbed.drives[index].inject_fault(code, testbed.host.now())
    return inject, lambda testbed: None


def _switch(index, name):
    def inject(testbed):
        with testbed.host.locked():
            setattr(testbed.drives[index].faults, name, True)

    def clear(testbed):
        with testbed.host.locked():
            setattr(testbed.drives[index].faults, name, False)
    return inject, clear


def _boot_failure(testbed):
    with testbed.host.locked():
        drive = testbed.drives[1]
        drive.faults.refuse_boot = True
        drive.power_cycle(testbed.host.now())


def _boot_fixed(testbed):
    with testbed.host.locked():
        drive = testbed.drives[1]
        drive.faults.refuse_boot = False
        drive.power_cycle(testbed.host.now())


def _sdo_timeout(testbed):
    # The drive restarts and then answers no SDO: the master must notice the restart and,
    # on recover, report the SDO timeout instead of enabling a drive it could not configure.
    with testbed.host.locked():
        drive = testbed.drives[0]
        drive.faults.dropped_sdo_answers = 10 ** 6
        drive.power_cycle(testbed.host.now())


def _sdo_fixed(testbed):
    with testbed.host.locked():
        testbed.drives[0].faults.dropped_sdo_answers = 0


def _bus_gone(testbed):
    testbed.driver.master.network.bus.shutdown()


# kind: (inject, clear, text the fault reason contains, recovers on the first recover)
KINDS = {
    'EMCY fault q1': (*_emcy(0, 0x2310), 'EMCY 0x2310', True),
    'EMCY fault q2': (*_emcy(1, 0x4310), 'EMCY 0x4310', True),
    'heartbeat loss': (*_switch(0, 'silent_heartbeat'), 'heartbeat lost', True),
    'stale feedback': (*_switch(1, 'frozen_feedback'), 'feedback stale', True),
    'following error': (*_switch(0, 'stalled'), 'EMCY 0x8611 following error', True),
    'boot failure': (_boot_failure, _boot_fixed, 'q2', True),
    'SDO timeout': (_sdo_timeout, _sdo_fixed, 'q1', False),
    'CAN interface gone': (_bus_gone, lambda testbed: None, 'q', True),
}


@dataclass
class Row:
    """What one fault did, measured."""

    kind: str
    detect: float          # s from injection to the driver's fault
    halted: float          # s from injection to both slides at rest, not enabled
    aborted: str           # the goal's abort reason
    rejected: str          # the next goal's rejection reason
    recovered: float       # s from the recover call to the next goal's success
    fault: str             # the driver's fault text


def _goal(system, q1, q2):
    return system.send(*MODEL.tip(q1, q2))


def run_row(system, kind):
    """Inject one fault kind while a goal executes; return its Row (asserts the behaviour)."""
    inject, clear, text, first_recover_works = KINDS[kind]
    testbed = system.testbed
    diagnostics = []
    system.client.create_subscription(DiagnosticArray, 'diagnostics', diagnostics.append, 50)
    goal = _goal(system, 0.003, 0.045)

    def executing():
        return any(s.message == 'executing'
                   and {kv.key: kv.value for kv in s.values}.get('dither_cycle') == '0'
                   for s in system.history(goal))

    assert system.spin_until(executing, 5.0)
    if kind != 'following error':       # a stall shows only on a move longer than the window
        system.spin_until(lambda: False, 0.15)        # the slides are moving now
    start = time.monotonic()
    inject(testbed)
    master = testbed.driver.master
    assert system.spin_until(lambda: master.status == 'fault', 3.0), master.describe()
    detect = time.monotonic() - start
    assert text in master.fault, master.fault

    def halted():
        return all(drive.state is not State.OPERATION_ENABLED and drive.velocity_actual == 0.0
                   for drive in testbed.drives)

    assert system.spin_until(halted, 3.0)
    halted_after = time.monotonic() - start
    aborted = system.wait_terminal(goal, 5.0)
    assert aborted.message == 'aborted'
    reason = {kv.key: kv.value for kv in aborted.values}['reason']
    assert reason.startswith('driver fault:') or 'joint states lost' in reason, reason
    assert system.spin_until(lambda: any(
        status.level == DiagnosticStatus.ERROR for array in diagnostics
        for status in array.status), 2.0)
    rejected = system.wait_terminal(_goal(system, 0.001, 0.03), 5.0)
    assert rejected.message == 'rejected'
    rejection = {kv.key: kv.value for kv in rejected.values}['reason']
    recover = system.client.create_client(Trigger, 'crossstrip_driver/recover')
    if not first_recover_works:
        future = recover.call_async(Trigger.Request())
        assert system.spin_until(future.done, 3.0) and future.result().success
        assert system.spin_until(lambda: master.status == 'fault', 5.0)
        assert 'does not answer SDO' in master.fault, master.fault
    fault = master.fault
    clear(testbed)
    recovered_at = time.monotonic()
    future = recover.call_async(Trigger.Request())
    assert system.spin_until(future.done, 3.0) and future.result().success, future.result()
    assert system.spin_until(lambda: master.status == 'ready', 10.0), master.describe()
    done = system.wait_terminal(_goal(system, -0.002, 0.03), 15.0)
    assert done.message == 'succeeded', {kv.key: kv.value for kv in done.values}
    return Row(kind, detect, halted_after, reason, rejection, time.monotonic() - recovered_at,
               fault)
