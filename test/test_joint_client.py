"""``JointClient`` (the experiment's and calibration's client) against the whole stack."""

from crossstrip_ros.clients import JointClient, spinning
import pytest


def test_a_move_the_driver_ends_says_why_at_once(rig):
    bench = rig('system').ready(30.0)
    client = JointClient(bench.client.node)
    with spinning(bench.executor):
        client.wait_ready(10.0)
        client.move(0.001, 0.03)                       # the client works: the slides arrive
        bench.inject(0, lambda drive, now: drive.inject_fault(0x2310, now))
        # Not "did not reach ... within 30 s; is the driver ready?": the driver's own words.
        with pytest.raises(RuntimeError) as raised:
            client.move(-0.001, 0.04, timeout=30.0)
    assert str(raised.value).startswith(
        'the driver ended the move: fault: q1: drive reported EMCY 0x2310 continuous '
        'over-current (error register 0x03: generic, current); call recover; the slides '
        'stopped short of q1 -1.000 mm, q2 40.000 mm (last joint state ('), raised.value
