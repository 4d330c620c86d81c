"""Commissioning: ``~/sdo_read`` and ``~/sdo_write`` of the driver, judged by the bus."""

import struct

import canopen
from crossstrip_ros.driver import commissioning
from crossstrip_ros.driver.commissioning import CommissioningError
from crossstrip_ros.resources import shared_file
from crossstrip_testing import call, sdo_writes
import pytest
from std_srvs.srv import SetBool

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
    # The bytes of the drive's own answer on the bus (an expedited upload: data at 4...8).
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
