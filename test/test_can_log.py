"""The driver's ``can_log``: every frame it sends and receives, in python-can's formats."""

import struct

import can
from crossstrip_ros.clients import can_decode
from crossstrip_ros.driver.can_log import CanLog, CanLogError
from crossstrip_testing import set_points
import pytest


def logged_set_points(frames, node_id):
    """Return the new set-points (controlword 0x3F, bit 4 rising) of one drive in a log."""
    points, previous = [], None
    for frame in frames:
        data = bytes(frame.data)
        if frame.arbitration_id != 0x200 + node_id or len(data) != 6:
            continue
        if data[0] == 0x3F and data != previous:
            points.append(struct.unpack('<Hi', data)[1])
        previous = data
    return points


@pytest.mark.parametrize('suffix', ['log', 'asc'])
def test_a_move_is_in_the_log_as_the_bus_carried_it(rig, tmp_path, capsys, suffix):
    path = tmp_path / f'bus.{suffix}'
    bench = rig('driver', parameters={'can_log': str(path)}).ready()
    bench.client.send_joints(['q1'], [-0.002])
    states = bench.client.joint_states
    assert bench.until(lambda: states and abs(states[-1].position[0] + 0.002) < 1e-9)
    bench.close()                           # the driver's shutdown ends the file
    frames = list(can.LogReader(str(path)))
    # What we sent (the set-point, our heartbeat, the SDO requests of the boot) and what the
    # drives sent (their heartbeats, TPDOs, SDO answers), as the rig's own recorder saw them.
    assert logged_set_points(frames, 1) == set_points(bench.recorder, 1) == [-2000]
    ids = {frame.arbitration_id for frame in frames}
    assert {0x77F, 0x601, 0x201, 0x701, 0x702, 0x581, 0x181, 0x182} <= ids, sorted(ids)
    stamps = [frame.timestamp for frame in frames]
    assert stamps == sorted(stamps) or max(a - b for a, b in zip(stamps, stamps[1:])) < 0.05
    # can_decode reads it back in words: the boot, the configuration, the move.
    assert can_decode.main([str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    said = [line[42:] for line in lines]    # after the time, the id and the data columns
    assert len(lines) == len(frames)
    for expected in ('NMT reset communication node 1', 'boot-up node 1', 'NMT start node 1',
                     'heartbeat node 127: operational', 'heartbeat node 2: operational',
                     'SDO written node 1 0x6060:00 Modes of operation',
                     'RPDO1 node 1: controlword 0x003F (enable operation, new set-point, '
                     'change set immediately), target position -2000'):
        assert expected in said, expected
    assert any(line.startswith('SDO write node 1 0x6060:00 Modes of operation = 1')
               for line in said)
    assert any(line.startswith('TPDO1 node 1: statusword ') and 'operation enabled' in line
               and line.endswith('position actual -2000') for line in said)


def test_a_log_that_cannot_be_written_is_refused_by_name(tmp_path):
    with pytest.raises(CanLogError, match=r"can_log '/nonexistent/dir/bus.log': "):
        CanLog('/nonexistent/dir/bus.log')
    with pytest.raises(CanLogError, match=r"can_log '.*bus.xyz': "):
        CanLog(str(tmp_path / 'bus.xyz'))


@pytest.mark.parametrize('can_id, data, words', [
    (0x000, '8201', 'NMT reset communication node 1'),
    (0x000, '0100', 'NMT start all nodes'),
    (0x080, '', 'SYNC'),
    # CiA 301: EMCY 0x8130 (life guard or heartbeat), error register 0x11 (bits 0 and 4).
    (0x082, '3081110000000000', 'EMCY node 2: 0x8130 life guard or heartbeat error (error '
                                'register 0x11: generic, communication)'),
    (0x082, '0000000000000000', 'EMCY node 2: error reset (no error)'),
    (0x77F, '05', 'heartbeat node 127: operational'),
    (0x702, '7f', 'heartbeat node 2: pre-operational'),
    # Expedited download of 4 bytes (0x23) to 0x6081:00, 20000 = 0x4E20.
    (0x601, '23816000204e0000', 'SDO write node 1 0x6081:00 Profile velocity = 20000 '
                                '(0x00004E20)'),
    # Upload answer of 4 bytes (0x43) from 0x6064:00, signed: -2000 = 0xFFFFF830.
    (0x581, '4364600030f8ffff', 'SDO answer node 1 0x6064:00 Position actual value = '
                                '-2000'),
    (0x581, '8000100000000206', 'SDO abort answer node 1 0x1000:00 Device type: Object does '
                                'not exist'),
    # Controlword 0x000F with halt (bit 8); statusword 0x0218: fault, bit 9 (remote).
    (0x201, '0f01d0070000', 'RPDO1 node 1: controlword 0x010F (enable operation, halt), '
                            'target position 2000'),
    (0x181, '1802e8030000', 'TPDO1 node 1: statusword 0x0218 (fault), position actual 1000'),
    (0x123, '00', '0x123: not a frame this driver uses'),
])
def test_frames_in_words_as_cia_301_and_402_spell_them(can_id, data, words):
    from crossstrip_ros.cia402.words import Dictionary, frame_words
    from crossstrip_ros.resources import shared_file

    dictionary = Dictionary(shared_file('config/slide_drive.eds'))
    assert frame_words(can_id, bytes.fromhex(data), dictionary) == words


def test_a_log_that_cannot_be_read_exits_2_with_one_line(tmp_path, capsys):
    broken = tmp_path / 'broken.log'
    broken.write_text('(1.0) vcan0 not-a-frame\n')
    for path in (tmp_path / 'missing.log', broken):
        assert can_decode.main([str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f'can_decode: error: cannot read {path}: ') and \
            err.count('\n') == 1, err
