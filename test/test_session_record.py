"""
The session record says what the drives did, and a record that cannot be read is unclean.

A homing method that zeroes where the slides stand (35, 37) trusts the record: after a clean
stop it homes by itself, after anything else it waits for ``home`` and says why.
"""

import os

from crossstrip_ros.driver.session import default_path, SessionRecord
from crossstrip_ros.driver.state import DriverState
import pytest
import yaml


def _record_path(ros_home, channel):
    return default_path('/crossstrip_driver', 'virtual', channel)


@pytest.mark.parametrize('text', ['state: [running\n', '\x00\xff\xfe garbage', '42\n',
                                  'state: paused\n'])
def test_a_record_that_cannot_be_read_counts_as_an_unclean_stop(tmp_path, text):
    path = tmp_path / 'record.yaml'
    path.write_bytes(text.encode('latin-1'))
    why = SessionRecord(str(path)).unclean_stop()
    # Before: '' -- a clean stop, and homing 35 re-zeroed wherever the slides stood.
    assert why.startswith(f'the session record {path} cannot be read ('), why
    assert why.endswith('how the previous driver stopped is unknown')


def test_no_record_is_a_first_start_and_a_clean_one_is_clean(tmp_path):
    record = SessionRecord(str(tmp_path / 'none.yaml'))
    assert record.unclean_stop() == ''
    record.mark_stopped({'q1': 0.0012345678, 'q2': 0.026756000000000002})
    assert record.unclean_stop() == ''
    # The joints to the micrometre: what the figures mean (no float noise in the file).
    assert yaml.safe_load(open(record.path))['joints'] == {'q1': 0.001235, 'q2': 0.026756}
    record.mark_unclean('q1: not seen disabled', {})
    assert record.unclean_stop().endswith('did not see its drives stop cleanly (q1: not seen '
                                          'disabled)')


def test_the_driver_does_not_home_on_an_unreadable_record_and_says_why(rig, ros_home, channel):
    path = _record_path(ros_home, channel)
    os.makedirs(os.path.dirname(path))
    with open(path, 'w') as out:
        out.write('state: [running\n')
    setup = rig('driver')
    assert setup.until(lambda: setup.master is not None and setup.master.state is
                       DriverState.HALTED and setup.master.reason.startswith('not homed'), 10.0)
    assert 'cannot be read' in setup.master.reason and 'call home' in setup.master.reason
    assert all(not axis.homed for axis in setup.master.axes)


def test_a_stop_the_drives_were_not_seen_to_make_is_recorded_unclean(rig, ros_home, channel):
    setup = rig('driver').ready()
    setup.client.send_joints(['q2'], [0.050])
    assert setup.until(lambda: setup.drives[1].velocity_actual > 0.0, 5.0)
    for index in (0, 1):                        # the cable is cut: nothing in, nothing out
        setup.set_fault(index, 'disconnected')
    setup.node.close()
    record = yaml.safe_load(open(_record_path(ros_home, channel)))
    # Before: 'stopped', what the driver meant to do, and the next start trusted it.
    assert record['state'] == 'unclean', record
    assert 'not seen disabled' in record['why'] and 'not at standstill' in record['why'], \
        record['why']
    assert SessionRecord(_record_path(ros_home, channel)).unclean_stop().startswith(
        'the previous driver (pid ')


def test_a_clean_stop_is_recorded_clean(rig, ros_home, channel):
    setup = rig('driver').ready()
    setup.node.close()
    record = yaml.safe_load(open(_record_path(ros_home, channel)))
    assert record['state'] == 'stopped' and record['joints'] == {'q1': 0.0, 'q2': 0.035}
