"""The driver's ``can_log``: every frame it sends and receives, in python-can's formats."""

import struct

import can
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
def test_a_move_is_in_the_log_as_the_bus_carried_it(rig, tmp_path, suffix):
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


def test_a_log_that_cannot_be_written_is_refused_by_name(tmp_path):
    with pytest.raises(CanLogError, match=r"can_log '/nonexistent/dir/bus.log': "):
        CanLog('/nonexistent/dir/bus.log')
    with pytest.raises(CanLogError, match=r"can_log '.*bus.xyz': "):
        CanLog(str(tmp_path / 'bus.xyz'))
