"""
The drive's own reactions, set at configure: a fault brakes, a lost master faults and brakes.

The shipped dictionaries carry coasting vendor defaults (fault reaction 0x605E = 0, abort
connection 0x6007 = 0, shutdown / disable operation 0x605B / 0x605C = 0), as many commercial
drives do; the simulated drives honour them. Judged at the drives: the values they hold after
configure, where their slides stop, and the power-stage cuts they count.
"""

import re

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.slide_sim import DEFAULT_EDS
from crossstrip_testing import slide_axes
import pytest

REACTIONS = {0x605E: 2, 0x6007: 1, 0x605B: 1, 0x605C: 1, 0x605D: 1}


def fixed_dictionary(tmp_path, values):
    """Return an EDS like the shipped one with the given objects fixed (const) at ``values``."""
    text = open(DEFAULT_EDS).read()
    for index, value in values.items():
        section = re.search(rf'\[{index:04X}\]\n(.*?)\n\n', text, re.S)
        body = re.sub(r'AccessType=\w+', 'AccessType=const', section.group(1))
        body = re.sub(r'DefaultValue=\S+', f'DefaultValue={value}', body)
        text = text[:section.start(1)] + body + text[section.end(1):]
    path = tmp_path / 'fixed_reactions.eds'
    path.write_text(text)
    return str(path)


def test_the_shipped_dictionary_coasts_until_configured_then_every_reaction_brakes(rig):
    setup = rig()
    assert [setup.drives[0].value(index) for index in REACTIONS] == [0, 0, 0, 0, 1]
    setup.ready()
    for drive in setup.drives:
        assert {index: drive.value(index) for index in REACTIONS} == REACTIONS
    assert setup.master.coasting_reactions == ''
    assert all(axis.warnings == [] for axis in setup.master.axes)


def _moving_then_master_gone(setup):
    """Start a long q2 move, then stop our heartbeat and the master's steps (a dead master)."""
    assert setup.master.move({'q2': 0.049})[0]
    assert setup.until(lambda: setup.drives[1].velocity_actual >= 19000, 3.0)   # cruising
    setup.master.heartbeat.stop()
    start = setup.drives[1].slide_position
    assert setup.recorder.wait_for(lambda: setup.drives[1].velocity_actual == 0.0
                                   and setup.drives[1].state is not State.OPERATION_ENABLED
                                   or setup.drives[1].slide_position >= 13999, 3.0)
    return start


def test_a_dead_master_faults_the_drives_and_they_brake_on_their_quick_stop_ramp(rig):
    setup = rig().ready()
    start = _moving_then_master_gone(setup)
    drive = setup.drives[1]
    assert setup.recorder.wait_for(lambda: drive.state is State.FAULT, 2.0), drive.state
    # At 20 mm/s on the 0.5 m/s^2 quick stop ramp: 0.4 mm of braking once it faulted, within
    # the 0.3 s consumer time plus a heartbeat period of cruising (7 mm at most): far short
    # of the 14 mm to its target, and under power all the way.
    assert drive.slide_position - start < 8000
    assert drive.power_cuts == []


def test_a_drive_whose_abort_connection_is_fixed_at_0_runs_on_and_the_driver_said_so(
        rig, tmp_path):
    eds = fixed_dictionary(tmp_path, {0x6007: 0})
    setup = rig(axes=slide_axes(eds=eds), eds=eds).ready()
    q2 = setup.master.axes[1]
    note = ('q2: 0x6007 (abort connection option code) is 0 (fixed): if our heartbeat stops, '
            'the slide runs on or coasts')
    assert note in q2.warnings and note in setup.master.coasting_reactions
    _moving_then_master_gone(setup)
    drive = setup.drives[1]
    assert setup.recorder.wait_for(lambda: drive.slide_position == 14000, 3.0)
    assert drive.state is State.OPERATION_ENABLED        # nobody stopped it


def test_a_fixed_coasting_fault_reaction_is_warned_and_named_in_halts_answer(rig, tmp_path):
    from std_srvs.srv import Trigger
    from crossstrip_testing import call

    eds = fixed_dictionary(tmp_path, {0x605E: 0})
    setup = rig('driver', eds=eds).ready()
    note = ('0x605E (fault reaction option code) is 0 (fixed): a fault lets the slide coast')
    assert all(f'{joint}: {note}' in axis.warnings
               for joint, axis in zip(('q1', 'q2'), setup.master.axes))
    answer = call(setup, Trigger, 'crossstrip_driver/halt', Trigger.Request())
    assert answer.success and f'q1: {note}' in answer.message and f'q2: {note}' in \
        answer.message, answer.message
    assert setup.until(lambda: any(f'q1: {note}' in value for array in
                                   setup.client.diagnostics for status in array.status
                                   for value in (kv.value for kv in status.values)), 3.0)


@pytest.mark.parametrize('fault_reaction, cuts', [(2, 0), (0, 1)])
def test_a_fault_while_moving_brakes_or_coasts_as_the_drive_was_set(rig, tmp_path,
                                                                    fault_reaction, cuts):
    eds = DEFAULT_EDS if fault_reaction == 2 else fixed_dictionary(tmp_path, {0x605E: 0})
    setup = rig(axes=slide_axes(eds=eds), eds=eds).ready()
    assert setup.master.move({'q2': 0.049})[0]
    assert setup.until(lambda: setup.drives[1].velocity_actual >= 19000, 3.0)
    setup.inject(1, lambda drive, now: drive.inject_fault(0x2310, now))
    assert setup.until(lambda: setup.master.state is DriverState.FAULT)
    assert setup.until(lambda: setup.drives[1].velocity_actual == 0.0, 3.0)
    assert len(setup.drives[1].power_cuts) == cuts
