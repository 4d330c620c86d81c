"""What ``send_goal`` prints of a goal_status: numbers to the precision that means something."""

from crossstrip_ros.clients.send_goal import describe, shown
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue


def status(message, **values):
    return DiagnosticStatus(message=message, hardware_id='7.000000000', values=[
        KeyValue(key=k, value=v) for k, v in values.items()])


def test_joints_are_printed_to_the_micrometre_and_other_metres_to_six_digits():
    accepted = status('accepted', q1='0.0', q2='0.029457000000000004')
    assert describe(accepted) == 'accepted: goal 7.000000000, joints q1 0.000000 m, q2 ' \
                                 '0.029457 m'
    done = status('succeeded', goal_x='0.03519339522868468', q2='0.026756000000000002',
                  tip_error='1.2345678901e-07', dither_cycle='5', path='straight',
                  measured_error='nan')
    assert describe(done) == ('succeeded (goal_x 0.0351934, q2 0.026756, tip_error 1.23457e-07, '
                              'dither_cycle 5, path straight, measured_error nan)')


def test_text_and_counts_are_printed_as_they_are():
    assert shown('path', 'straight') == 'straight'
    assert shown('iterations', '12') == '12'
    assert shown('corrections', 3) == '3'
    assert shown('q1', float('inf')) == 'inf'
