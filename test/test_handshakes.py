"""The set-point handshake and the homing procedure, step by step against the CiA 402 words."""

from crossstrip_ros.driver.boot import AxisError
from crossstrip_ros.driver.handshakes import HomingProcedure, HomingStep, Send, \
    SetPointHandshake, SetPointPhase
import pytest

# Written out from CiA 402 (profile position and homing mode), not from our constants.
NEW_SET_POINT = 0x3F     # enable operation + bit 4 (new set-point) + bit 5 (change at once)
HOLD = 0x2F              # enable operation + bit 5, bit 4 low
HOMING_START = 0x1F      # enable operation + bit 4 (homing operation start)
ACK = True
OPERATION_ENABLED_READY = 0x0637        # operation enabled, target reached, remote
HOMING_ATTAINED = 0x1637                # ... and bit 12 (homing attained)
HOMING_ERROR = 0x2237                   # operation enabled and bit 13 (homing error)


def test_a_set_point_goes_out_at_once_and_is_released_after_its_acknowledgement():
    handshake = SetPointHandshake()
    assert handshake.offer(1000) == Send(NEW_SET_POINT, 1000, True)
    assert handshake.step(not ACK, 0.01) is None                # the drive has not seen it yet
    assert handshake.step(ACK, 0.02) == Send(HOLD)               # bit 4 low
    assert handshake.step(ACK, 0.01) is None                     # the drive still acknowledges
    assert handshake.step(not ACK, 0.02) is None                 # done: nothing waits
    assert handshake.phase is SetPointPhase.IDLE
    assert handshake.offer(2000) == Send(NEW_SET_POINT, 2000, True)


def test_set_points_during_a_handshake_wait_and_only_the_latest_goes_out():
    handshake = SetPointHandshake()
    handshake.offer(1000)
    assert handshake.offer(1500) is None
    assert handshake.offer(1700) is None
    assert handshake.step(ACK, 0.01) == Send(HOLD)
    assert handshake.step(not ACK, 0.01) == Send(NEW_SET_POINT, 1700, True)
    assert handshake.pending is None
    assert handshake.phase is SetPointPhase.AWAITING_ACK


def test_an_unanswered_controlword_is_sent_again_after_100_ms():
    handshake = SetPointHandshake()
    handshake.offer(1000)
    assert handshake.step(not ACK, 0.09) is None
    assert handshake.step(not ACK, 0.11) == Send(NEW_SET_POINT)   # the same target again
    handshake.step(ACK, 0.01)
    assert handshake.step(ACK, 0.09) is None
    assert handshake.step(ACK, 0.11) == Send(HOLD)


def test_clear_forgets_the_exchange_and_what_waits():
    handshake = SetPointHandshake()
    handshake.offer(1000)
    handshake.offer(1500)
    handshake.clear()
    assert handshake.step(ACK, 1.0) is None
    assert handshake.offer(900) == Send(NEW_SET_POINT, 900, True)


def test_homing_runs_its_phases_in_order():
    homing = HomingProcedure('q1', now=0.0, timeout=10.0)
    assert not homing.in_homing_mode
    assert homing.mode_taken() is False              # in homing mode now
    assert homing.step(0.1, False, 0x0233, HOLD) == (HomingStep.POWER, None)
    assert homing.step(0.2, True, OPERATION_ENABLED_READY, 0x0F) == (HomingStep.SEND, HOLD)
    assert homing.step(0.3, True, OPERATION_ENABLED_READY, HOLD) == \
        (HomingStep.SEND, HOMING_START)              # the rising edge of bit 4
    assert homing.step(0.4, True, OPERATION_ENABLED_READY & ~0x0400, HOMING_START) == \
        (HomingStep.WAIT, None)                      # searching
    assert homing.step(0.5, True, HOMING_ATTAINED, HOMING_START) == (HomingStep.FINISH, HOLD)
    assert not homing.in_homing_mode
    assert homing.mode_taken() is True               # back in profile position mode: done


def test_homing_needs_target_reached_beside_homing_attained():
    homing = HomingProcedure('q1', now=0.0, timeout=10.0)
    homing.mode_taken()
    homing.step(0.1, True, OPERATION_ENABLED_READY, HOLD)
    assert homing.step(0.2, True, HOMING_ATTAINED & ~0x0400, HOMING_START) == \
        (HomingStep.WAIT, None)


def test_homing_fails_on_the_drives_error_and_on_its_deadline():
    homing = HomingProcedure('q2', now=0.0, timeout=10.0)
    homing.mode_taken()
    homing.step(0.1, True, OPERATION_ENABLED_READY, HOLD)
    with pytest.raises(AxisError, match=r'q2: the drive reported a homing error '
                                        r'\(statusword 0x2237\)'):
        homing.step(0.2, True, HOMING_ERROR, HOMING_START)
    late = HomingProcedure('q2', now=0.0, timeout=10.0)
    late.mode_taken()
    with pytest.raises(AxisError, match='q2: homing did not finish within 10.0 s'):
        late.step(10.01, True, OPERATION_ENABLED_READY, HOLD)
