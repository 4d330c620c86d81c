"""Commissioning: ``~/sdo_read`` and ``~/sdo_write`` of the driver, judged by the bus."""

import struct

import canopen
from crossstrip_ros.driver import commissioning
from crossstrip_ros.driver.commissioning import CommissioningError
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.resources import shared_file
from crossstrip_testing import call, sdo_writes
import pytest
from std_srvs.srv import SetBool, Trigger

SHIPPED_EDS = shared_file('config/slide_drive.eds')
VENDOR_EDS = shared_file('config/joint_drive_absolute.eds')


@pytest.fixture(scope='module')
def dictionary():
    return canopen.import_od(SHIPPED_EDS)


def test_what_the_driver_configures_is_refused_naming_its_owner():
    assert commissioning.write_refusal(0x6081, '') == \
        '0x6081 is configured by the driver: set profile_velocity instead'
    assert 'heartbeat_period' in commissioning.write_refusal(0x1017, '')
    assert 'RPDO mapping' in commissioning.write_refusal(0x1600, '')
    assert 'drive reactions' in commissioning.write_refusal(0x605E, '')
    assert commissioning.write_refusal(0x6065, 'operation enabled') == \
        'the axis is powered (operation enabled): disable it first (enable false)'
    assert commissioning.write_refusal(0x6065, '') == ''
    with pytest.raises(CommissioningError, match='index 0x10000 is outside'):
        commissioning.check_index(0x10000, 0)


def test_values_are_encoded_and_decoded_by_the_eds_type(dictionary):
    following = commissioning.variable(dictionary, 0x6065, 0)    # UNSIGNED32
    assert commissioning.describe(following)[1] == 'UNSIGNED32'
    assert commissioning.encode(following, '5000') == struct.pack('<I', 5000)
    assert commissioning.encode(following, '0x10') == struct.pack('<I', 16)
    assert commissioning.decode(following, struct.pack('<I', 5000)) == '5000 (0x1388)'
    with pytest.raises(CommissioningError, match="'-1' is not a value of UNSIGNED32"):
        commissioning.encode(following, '-1')
    with pytest.raises(CommissioningError, match="'abc' is not a value of UNSIGNED32"):
        commissioning.encode(following, 'abc')
    position = commissioning.variable(dictionary, 0x6064, 0)      # INTEGER32
    assert commissioning.decode(position, struct.pack('<i', -2000)) == '-2000 (0xFFFFFFFFFFFFF830)'
    with pytest.raises(CommissioningError, match='no such object'):
        commissioning.encode(None, '1')


def sdo_answers(recorder, node_id):
    """Return the data of every SDO answer a node sent (the bus's word, not ours)."""
    return [bytes(data) for data in recorder.data(0x580 + node_id)]


def read(rig, joint, index, subindex=0):
    from crossstrip_interfaces.srv import SdoRead
    return call(rig, SdoRead, 'crossstrip_driver/sdo_read', SdoRead.Request(
        joint=joint, index=index, subindex=subindex), 15.0)


def write(rig, joint, index, subindex, value):
    from crossstrip_interfaces.srv import SdoWrite
    return call(rig, SdoWrite, 'crossstrip_driver/sdo_write', SdoWrite.Request(
        joint=joint, index=index, subindex=subindex, value=value), 15.0)


def test_a_read_answers_as_the_drive_did_with_the_objects_name_and_type(rig):
    bench = rig('driver').ready()
    answer = read(bench, 'q2', 0x1000)
    assert answer.success, answer.message
    assert (answer.name, answer.data_type) == ('Device type', 'UNSIGNED32')
    # The bytes of the drive's own answer on the bus (an expedited upload: data at 4...8),
    # once the recorder's thread has it too.
    assert bench.until(lambda: any(d[0] & 0xE0 == 0x40 and struct.unpack_from('<H', d, 1)[0]
                                   == 0x1000 for d in sdo_answers(bench.recorder, 2)))
    last = sdo_answers(bench.recorder, 2)[-1]
    assert last[0] & 0xE0 == 0x40 and struct.unpack_from('<HB', last, 1) == (0x1000, 0)
    assert bytes(answer.raw) == last[4:8]
    assert answer.value.startswith(str(struct.unpack('<I', last[4:8])[0]))
    # A missing object: the drive's abort in words; an unknown joint: refused, no frame.
    missing = read(bench, 'q1', 0x2FFF)
    assert not missing.success and 'SDO abort 0x06020000' in missing.message, missing.message
    frames = len(bench.recorder.data(0x601))
    unknown = read(bench, 'q3', 0x1000)
    assert not unknown.success and "unknown joint 'q3' (joints: q1, q2)" in unknown.message
    assert len(bench.recorder.data(0x601)) == frames


def test_a_write_is_refused_while_powered_or_owned_and_lands_once_disabled(rig):
    bench = rig('driver').ready()
    owned = write(bench, 'q1', 0x6081, 0, '20000')
    assert not owned.success and 'set profile_velocity instead' in owned.message
    powered = write(bench, 'q1', 0x6065, 0, '5000')
    assert not powered.success and \
        'the axis is powered (operation enabled): disable it first' in powered.message
    assert (0x6065, 0, 5000) not in sdo_writes(bench.recorder, 1)
    assert call(bench, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=False)).success
    bad = write(bench, 'q1', 0x6065, 0, 'abc')
    assert not bad.success and "'abc' is not a value of UNSIGNED32" in bad.message
    done = write(bench, 'q1', 0x6065, 0, '5000')
    assert done.success, done.message
    assert sdo_writes(bench.recorder, 1)[-1] == (0x6065, 0, 5000)       # on the bus
    assert read(bench, 'q1', 0x6065).value == '5000 (0x1388)'


def test_a_vendor_dictionary_names_and_types_its_own_objects(rig):
    bench = rig('driver', eds=VENDOR_EDS, absolute_encoder=True, positions=(1500, -4000),
                parameters={'eds_files': [VENDOR_EDS, VENDOR_EDS], 'homing_method': 0}).ready()
    # Its identity object as its EDS spells it (DefaultValue=0x000000E5), not as ours does.
    answer = read(bench, 'q1', 0x1018, 1)
    assert answer.success, answer.message
    assert (answer.name, answer.data_type, answer.value) == \
        ('Identity object: Vendor-ID', 'UNSIGNED32', '229 (0xE5)')
    assert bytes(answer.raw) == struct.pack('<I', 0xE5)
    # Its RPDO is the driver's: refused by index, whatever the vendor calls it.
    owned = write(bench, 'q1', 0x1400, 1, '0x201')
    assert not owned.success and 'RPDO communication' in owned.message


def nmt(rig, joint, command, timeout=15.0):
    from crossstrip_interfaces.srv import Nmt
    return call(rig, Nmt, 'crossstrip_driver/nmt', Nmt.Request(joint=joint, command=command),
                timeout)


def nmt_frames(recorder):
    """Return every NMT command on the bus as (command byte, node id): the bus's word."""
    return [(data[0], data[1]) for data in recorder.data(0x000)]


def boot_up_count(recorder, node_id):
    """Return how many boot-up messages a node sent."""
    return sum(1 for data in recorder.data(0x700 + node_id) if bytes(data[:1]) == b'\x00')


def disable(rig):
    assert call(rig, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=False)).success
    return rig


def test_nmt_is_refused_while_powered_and_a_stopped_drive_waits_for_recover(rig):
    bench = rig('driver').ready()
    sent = len(nmt_frames(bench.recorder))
    powered = nmt(bench, 'q1', 'stop')
    assert not powered.success and 'the axis is powered (operation enabled)' in powered.message
    unknown = nmt(disable(bench), 'q1', 'sleep')
    assert not unknown.success and "unknown NMT command 'sleep' (known: start, stop" in \
        unknown.message
    assert len(nmt_frames(bench.recorder)) == sent          # nothing went out for either
    answer = nmt(bench, 'q1', 'pre-operational')
    assert answer.success, answer.message
    assert bench.until(lambda: nmt_frames(bench.recorder)[sent:] == [(0x80, 1)])
    assert bench.until(lambda: bench.drives[0].nmt_state == 0x7F)   # as the drive says
    # The drive is out of the driver's hands: a fault that only recover ends, and motion refused.
    assert bench.until(lambda: bench.master.state is DriverState.FAULT)
    assert 'q1: NMT pre-operational by ~/nmt' in bench.master.reason
    # Pre-operational is where a drive is commissioned: SDO still answers.
    written = write(bench, 'q1', 0x6065, 0, '7000')
    assert written.success, written.message
    resets = len(nmt_frames(bench.recorder))
    assert call(bench, Trigger, 'crossstrip_driver/recover', Trigger.Request(), 15.0).success
    # Recover booted the drive again (reset communication, then start) and kept its homing.
    assert bench.until(lambda: nmt_frames(bench.recorder)[resets:] == [(0x82, 1), (0x01, 1)])
    assert bench.master.state is DriverState.READY and bench.drives[0].nmt_state == 0x05


def test_a_reset_node_boots_the_drive_again_and_loses_its_reference(rig):
    bench = disable(rig('driver').ready())
    assert write(bench, 'q2', 0x6065, 0, '7000').success
    sent, boot_ups = len(nmt_frames(bench.recorder)), boot_up_count(bench.recorder, 2)
    answer = nmt(bench, 'q2', 'reset-node')
    assert answer.success, answer.message
    assert 'drive configured again; the driver is disabled' in answer.message
    # On the bus: our reset node, the drive's boot-up, and the driver's own start.
    assert bench.until(lambda: nmt_frames(bench.recorder)[sent:] == [(0x81, 2), (0x01, 2)])
    assert boot_up_count(bench.recorder, 2) == boot_ups + 1
    # Reset node restored the drive's dictionary: the hand-written value is gone.
    assert read(bench, 'q2', 0x6065).value != '7000 (0x1B58)'
    assert bench.master.state is DriverState.HALTED
    # Its incremental encoder restarted where the slide stands: enabling leaves it not homed.
    assert call(bench, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True),
                15.0).success is False
    assert bench.until(lambda: 'q2: NMT reset-node by ~/nmt: its position reference is lost'
                       in bench.master.reason)
    assert 'q1:' not in bench.master.reason           # the other drive kept its reference


def test_a_reset_communication_keeps_the_reference_and_needs_a_disabled_driver(rig):
    bench = rig('driver').ready()
    halted = call(bench, Trigger, 'crossstrip_driver/halt', Trigger.Request())
    assert halted.success, halted.message
    refused = nmt(bench, 'q1', 'reset-communication')
    assert not refused.success and 'the axis is powered (quick stop active)' in refused.message
    answer = nmt(disable(bench), 'q1', 'reset-communication')
    assert answer.success and 'drive configured again' in answer.message, answer.message
    assert call(bench, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True),
                15.0).success
    assert bench.master.state is DriverState.READY


def test_a_reset_whose_boot_fails_is_answered_so_and_leaves_the_driver_in_fault(rig):
    bench = disable(rig('driver').ready())
    bench.set_fault(0, 'refuse_boot')
    answer = nmt(bench, 'q1', 'reset-communication', 30.0)
    assert not answer.success
    assert 'the drive was not configured again: fault: q1: drive node 1 did not answer' in \
        answer.message, answer.message
    assert bench.master.state is DriverState.FAULT


def test_a_vendor_drive_with_an_absolute_encoder_keeps_its_position_through_a_reset_node(rig):
    bench = rig('driver', eds=VENDOR_EDS, absolute_encoder=True, positions=(1500, -4000),
                parameters={'eds_files': [VENDOR_EDS, VENDOR_EDS], 'homing_method': 0}).ready()
    before = [axis.position_counts for axis in bench.master.axes]
    assert before == [1500, -4000]
    answer = nmt(disable(bench), 'q2', 'reset-node')
    assert answer.success, answer.message
    assert call(bench, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True),
                15.0).success
    # Nothing to home (homing_method 0): the drive's absolute reading is the joint, as before.
    assert bench.master.state is DriverState.READY
    assert [axis.position_counts for axis in bench.master.axes] == before


def test_an_enable_waits_for_a_write_in_flight_before_it_powers_the_axis(rig):
    from crossstrip_interfaces.srv import SdoWrite
    # This write waits its whole timeout (its answer is lost): 3 s, in which the enable comes,
    # on a busy machine too.
    bench = disable(rig('driver', parameters={'sdo_timeout': 3.0}).ready())
    bench.set_fault(0, 'dropped_sdo_answers', 1)
    writes = bench.client.service(SdoWrite, 'crossstrip_driver/sdo_write')
    enables = bench.client.service(SetBool, 'crossstrip_driver/enable')
    assert bench.until(lambda: writes.service_is_ready() and enables.service_is_ready())
    written = writes.call_async(SdoWrite.Request(joint='q1', index=0x6065, subindex=0,
                                                 value='6000'))

    def requests():
        return [t for t, _, d in bench.recorder.snapshot(0x601)
                if d[0] & 0xE0 == 0x20 and struct.unpack_from('<H', d, 1)[0] == 0x6065]
    assert bench.until(requests)
    enabled = enables.call_async(SetBool.Request(data=True))
    assert not written.done()                           # the enable comes while it is in flight
    assert bench.until(lambda: written.done() and enabled.done(), 15.0)
    assert not written.result().success and 'the drive did not answer (No SDO response ' \
        'received; sdo_timeout 3 s)' in written.result().message, written.result().message
    assert enabled.result().success, enabled.result().message
    # On the bus: no controlword toward operation enabled (shutdown, switch on, enable)
    # went to node 1 before the write had ended (its timeout, sdo_timeout after its request).
    powering = [t for t, _, d in bench.recorder.snapshot(0x201, since=requests()[0])
                if struct.unpack_from('<H', d)[0] & 0x8F in (0x06, 0x07, 0x0F)]
    timeout = bench.master.config.sdo_timeout
    assert powering and powering[0] - requests()[0] >= timeout - 0.01, \
        (powering[0] - requests()[0], timeout)


def test_a_write_still_waiting_when_a_stop_comes_is_dropped_and_answered_so(rig):
    from crossstrip_interfaces.srv import SdoWrite
    # The first write holds the worker for its whole timeout (its answer is lost): 3 s, time
    # for the second to queue behind it and the halt to come, on a busy machine too.
    bench = disable(rig('driver', parameters={'sdo_timeout': 3.0}).ready())
    bench.set_fault(0, 'dropped_sdo_answers', 1)
    writes = bench.client.service(SdoWrite, 'crossstrip_driver/sdo_write')
    assert bench.until(writes.service_is_ready)

    def write_q1(value):
        return writes.call_async(SdoWrite.Request(joint='q1', index=0x6065, subindex=0,
                                                  value=value))
    first = write_q1('6000')
    assert bench.until(lambda: sdo_writes(bench.recorder, 1)[-1:] == [(0x6065, 0, 6000)])
    second = write_q1('6001')
    jobs = bench.master.axes[0].jobs
    assert bench.until(lambda: jobs.waiting == 1)       # queued behind the first
    assert call(bench, Trigger, 'crossstrip_driver/halt', Trigger.Request()).success
    assert bench.until(lambda: first.done() and second.done(), 15.0)
    assert 'dropped before it reached the drive' in second.result().message
    assert (0x6065, 0, 6001) not in sdo_writes(bench.recorder, 1)
