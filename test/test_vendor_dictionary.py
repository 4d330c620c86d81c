"""A drive the driver was not written for: the dictionary of a commercial absolute drive."""

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.resources import shared_file
from crossstrip_testing import sdo_writes, slide_axes
import pytest

VENDOR_EDS = shared_file('config/joint_drive_absolute.eds')


def vendor_rig(rig, homing_method=0, **kwargs):
    axes = slide_axes(eds=VENDOR_EDS, q1={'homing_method': homing_method},
                      q2={'homing_method': homing_method})
    return rig(axes=axes, eds=VENDOR_EDS, absolute_encoder=True, positions=(1500, -4000),
               **kwargs)


def test_boot_move_fault_recover_on_an_absolute_drive(rig):
    setup = vendor_rig(rig).ready()
    # Absolute position: no homing; the position is what the encoder reads from power-on.
    assert [f.position for f in setup.master.feedback()] == pytest.approx([0.0015, 0.031])
    assert all(axis.homed for axis in setup.master.axes)
    writes = {(index, sub) for index, sub, _ in sdo_writes(setup.recorder, 1)}
    # Nothing written that the dictionary fixes or lacks.
    assert not writes & {(0x6098, 0), (0x6099, 1), (0x6099, 2), (0x609A, 0), (0x6084, 0),
                         (0x607C, 0)}
    assert {(0x1017, 0), (0x1016, 1), (0x6081, 0), (0x6083, 0), (0x607D, 1), (0x6060, 0)} \
        <= writes
    assert sorted(setup.master.axes[0].warnings) == [
        "q1: the drive's dictionary lacks 0x6084:00; not configured"]
    assert setup.master.home() == (False, 'no homing configured (homing_method 0: absolute '
                                          'positions)')
    assert setup.master.move({'q1': -0.002, 'q2': 0.040})[0]
    assert setup.until(lambda: [d.position_actual for d in setup.drives] == [-2000, 5000])
    setup.inject(0, lambda drive, now: drive.inject_fault(0x2310, now))
    assert setup.until(lambda: setup.master.state is DriverState.FAULT)
    assert 'q1: drive reported EMCY 0x2310' in setup.master.fault
    assert setup.until(lambda: setup.drives[1].state is State.QUICK_STOP_ACTIVE)
    assert setup.master.recover()[0]
    setup.ready()
    assert setup.master.move({'q1': 0.001})[0]
    assert setup.until(lambda: setup.drives[0].position_actual == 1000)


def test_a_power_cycle_keeps_an_absolute_position(rig):
    setup = vendor_rig(rig).ready()
    assert setup.master.move({'q1': 0.003})[0]
    assert setup.until(lambda: setup.drives[0].position_actual == 3000
                       and setup.drives[0].velocity_actual == 0.0)
    setup.inject(0, lambda drive, now: drive.power_cycle(now))
    assert setup.until(lambda: setup.master.state is DriverState.FAULT)
    assert setup.master.recover()[0]
    setup.ready()
    assert setup.master.feedback()[0].position == pytest.approx(0.003)


def test_a_parameter_the_dictionary_fixes_otherwise_stops_the_driver(rig):
    setup = vendor_rig(rig, homing_method=35)
    assert setup.until(lambda: setup.master.state is DriverState.FAULT)
    # Whichever axis finds it first (both configure at once) names it.
    error = setup.master.fatal
    assert error in [f'q{n} (node {n}): homing_method needs 35 in 0x6098:00 (Homing method), '
                     f'which the dictionary of the drive makes const (read-only), and the '
                     f'drive has 37' for n in (1, 2)]
    assert setup.master.fault == error
    accepted, reason = setup.master.recover()
    assert not accepted and reason.startswith(f'cannot recover: {error}; change the parameter')
    assert (0x6098, 0, 35) not in sdo_writes(setup.recorder, 1)       # read, never written


def test_the_fixed_value_it_has_is_read_and_accepted(rig):
    setup = vendor_rig(rig, homing_method=37).ready()      # 37 = the drive's own: homes
    assert (0x6098, 0, 37) not in sdo_writes(setup.recorder, 1)
    assert any(data[:4] == bytes([0x40, 0x98, 0x60, 0x00])          # an SDO upload of 0x6098
               for data in setup.recorder.data(0x601))
    assert all(axis.homed for axis in setup.master.axes)
