"""The CiA 402 tables, the EMCY and SDO abort texts, and the unit conversion."""

from crossstrip_ros.cia402.codes import emcy_text, sdo_abort_text
from crossstrip_ros.cia402.scaling import JointScaling
from crossstrip_ros.cia402.statemachine import decode_state, next_controlword, State, STATE_BITS
import pytest


@pytest.mark.parametrize('statusword, state', [
    (0x0000, State.NOT_READY_TO_SWITCH_ON),
    (0x0250, State.SWITCH_ON_DISABLED),     # with remote and voltage bits, still 0x40 coded
    (0x0231, State.READY_TO_SWITCH_ON),
    (0x0233, State.SWITCHED_ON),
    (0x0637, State.OPERATION_ENABLED),      # target reached, remote
    (0x1237, State.OPERATION_ENABLED),      # set-point acknowledge
    (0x0217, State.QUICK_STOP_ACTIVE),
    (0x021F, State.FAULT_REACTION_ACTIVE),
    (0x0218, State.FAULT),
])
def test_statusword_decoding(statusword, state):
    assert decode_state(statusword) is state


# CiA 402 (IEC 61800-7-201), the statusword's state coding, written out from the standard's
# table: bits 0-3 (ready to switch on, switched on, operation enabled, fault), 5 (quick stop)
# and 6 (switch on disabled); x = either. Low bit first is the rightmost character.
STANDARD = {
    State.NOT_READY_TO_SWITCH_ON: 'x0xx0000',
    State.SWITCH_ON_DISABLED: 'x1xx0000',
    State.READY_TO_SWITCH_ON: 'x01x0001',
    State.SWITCHED_ON: 'x01x0011',
    State.OPERATION_ENABLED: 'x01x0111',
    State.QUICK_STOP_ACTIVE: 'x00x0111',
    State.FAULT_REACTION_ACTIVE: 'x0xx1111',
    State.FAULT: 'x0xx1000',
}


def standard_state(statusword):
    """Return the state the standard's table gives a statusword (None: no state)."""
    low = format(statusword & 0xFF, '08b')
    matches = [state for state, pattern in STANDARD.items()
               if all(p in ('x', b) for p, b in zip(pattern, low))]
    assert len(matches) <= 1
    return matches[0] if matches else None


def test_every_statusword_decodes_as_the_standard_says():
    # All 65 536 statuswords: bits 4 and 7-15 never change the state.
    for statusword in range(0x10000):
        expected = standard_state(statusword)
        if expected is not None:
            assert decode_state(statusword) is expected, hex(statusword)
    for state, bits in STATE_BITS.items():
        assert standard_state(bits) is state


@pytest.mark.parametrize('state, controlword', [
    (State.SWITCH_ON_DISABLED, 0x06),      # shutdown
    (State.READY_TO_SWITCH_ON, 0x07),      # switch on
    (State.SWITCHED_ON, 0x0F),             # enable operation
    (State.QUICK_STOP_ACTIVE, 0x0F),       # transition 16
    (State.FAULT, 0x80),                   # fault reset
    (State.OPERATION_ENABLED, None),
    (State.FAULT_REACTION_ACTIVE, None),   # the drive moves on by itself
    (State.NOT_READY_TO_SWITCH_ON, None),
    (None, None),                          # no statusword heard yet
])
def test_path_to_operation_enabled(state, controlword):
    assert next_controlword(state, State.OPERATION_ENABLED) == controlword


def test_path_to_disabled_and_to_quick_stop():
    assert next_controlword(State.OPERATION_ENABLED, State.SWITCH_ON_DISABLED) == 0x00
    assert next_controlword(State.FAULT, State.SWITCH_ON_DISABLED) == 0x80
    assert next_controlword(State.SWITCH_ON_DISABLED, State.SWITCH_ON_DISABLED) is None
    assert next_controlword(State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE) == 0x02
    assert next_controlword(State.SWITCHED_ON, State.QUICK_STOP_ACTIVE) is None


def test_emcy_and_abort_texts():
    assert emcy_text(0x8611, 0x21) == ('EMCY 0x8611 following error '
                                       '(error register 0x21: generic, device profile)')
    assert emcy_text(0x8130, 0x11) == ('EMCY 0x8130 life guard or heartbeat error '
                                       '(error register 0x11: generic, communication)')
    assert emcy_text(0x3333) == 'EMCY 0x3333 voltage'          # falls back to the category
    assert sdo_abort_text(0x06020000) == 'SDO abort 0x06020000: Object does not exist'
    assert sdo_abort_text(0x12345678) == 'SDO abort 0x12345678: unknown abort code'


def test_scaling_round_trip_and_rounding():
    q2 = JointScaling(counts_per_meter=1e6, offset=0.035)
    assert q2.to_counts(0.035) == 0
    assert q2.to_counts(0.0500004) == 15000     # rounded to the nearest count
    assert q2.to_meters(-15000) == pytest.approx(0.020, abs=1e-15)
    assert q2.limits_to_counts((0.02, 0.05)) == (-15000, 15000)
    flipped = JointScaling(counts_per_meter=-2000.0)
    assert flipped.limits_to_counts((-0.004, 0.004)) == (-8, 8)
    assert flipped.speed_to_counts(0.01) == 20


@pytest.mark.parametrize('kwargs', [{'counts_per_meter': 0.0},
                                    {'counts_per_meter': float('nan')},
                                    {'counts_per_meter': 1.0, 'offset': float('inf')}])
def test_bad_scaling(kwargs):
    with pytest.raises(ValueError):
        JointScaling(**kwargs)


def test_out_of_range_counts():
    with pytest.raises(ValueError, match='32-bit'):
        JointScaling(1e12).to_counts(0.01)
