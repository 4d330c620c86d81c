"""``calibrate`` on the running robot: the physical plant, and trackers that misbehave."""


from crossstrip_ros.clients import calibrate, in_plane_error, JointClient, spinning
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.data import load_csv
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.parameters import model_from
from geometry_msgs.msg import PointStamped
import numpy as np
import pytest
from sensor_msgs.msg import JointState
import yaml

NOMINAL = CrossStripModel()
FITTED = ('sheath_inner_diameter', 'length_change', 'q1_offset', 'q2_offset', 'base_rotation')


def open_loop_errors(client, model, goals):
    """Reach each goal by the model's IK (with the dither); return the tracked in-plane errors."""
    errors = []
    for x, z in goals:
        solution = model.inverse(x, z)
        assert solution.reachable
        client.reach(solution.q1, solution.q2)
        tip, _ = client.measure(20)
        errors.append(in_plane_error((x, z), tip))
    return np.array(errors)


@pytest.mark.study
def test_calibration_on_the_physical_plant_brings_the_open_loop_error_under_1_mm(
        rig, tmp_path, capsys):
    bench = rig('system', parameters={'tracker_seed': 11}).ready(30.0)
    client = JointClient(bench.client.node)
    out, fitted = tmp_path / 'lab.csv', tmp_path / 'lab.yaml'
    rng = np.random.default_rng(5)
    goals = [tuple(NOMINAL.tip(rng.uniform(-0.0035, 0.0035), rng.uniform(0.023, 0.047)))
             for _ in range(40)]
    with spinning(bench.executor):
        assert calibrate.main(['--out', str(out), '--yaml', str(fitted)]) == 0
        parameters = yaml.safe_load(fitted.read_text())['/**']['ros__parameters']
        calibrated = model_from(parameters)
        # Goals near the top of the nominal workspace (z ~ L) can lie outside the calibrated
        # one (the robot is shorter at negative q1): those would be rejected, so leave them.
        goals = [g for g in goals if calibrated.inverse(*g).reachable][:8]
        assert len(goals) >= 6
        nominal_errors = open_loop_errors(client, NOMINAL, goals)
        calibrated_errors = open_loop_errors(client, calibrated, goals)
    printed = capsys.readouterr().out
    # The paper's grid without its q1 = -4 mm column (the dither cannot end those pushing q1
    # in), reached as tip goals of the trajectory node.
    assert '28 configurations (paper; 7 with q1 under -3 mm left out' in printed, printed
    assert '[28/28] q1 =  +4.000 mm, q2 = 50.000 mm' in printed
    assert 'held out of the fit (5-fold)' in printed and '<- chosen' in printed
    assert len(load_csv(out)) == 28 and set(FITTED) <= set(parameters)
    # The plant's base is turned by 0.04 rad; the fit's base rotation also stands in for the
    # friction's bias, which turns the tip as it does (4 b / d).
    assert parameters['base_rotation'] == pytest.approx(0.05, abs=0.02)
    assert nominal_errors.mean() > 2.5e-3
    assert calibrated_errors.mean() <= 1.0e-3, calibrated_errors


class FakeTracker:
    """A tracker of the test's: frames of a fixed point at 60 Hz, in a frame of its choosing."""

    def __init__(self, node, frame='crossstrip_base', point=(0.0, 0.0, 0.078),
                 stop_at_q2=None):
        self.frame, self.point, self.stop_at_q2 = frame, point, stop_at_q2
        self.stopped = False
        self.publisher = node.create_publisher(PointStamped, 'tip_measured', qos.JOINT_STATES)
        node.create_subscription(JointState, 'joint_command', self._on_command, qos.COMMANDS)
        self.node = node
        node.create_timer(1.0 / 60.0, self._on_frame)

    def _on_command(self, msg):
        if self.stop_at_q2 is not None and abs(msg.position[1] - self.stop_at_q2) < 1e-9:
            self.stopped = True

    def _on_frame(self):
        if self.stopped:
            return
        msg = PointStamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.frame
        msg.point.x, msg.point.y, msg.point.z = self.point
        self.publisher.publish(msg)


@pytest.mark.parametrize('tracker, message', [
    ({'frame': 'polaris'}, '0 of 5 tip_measured frames in crossstrip_base within 2.0 s; '),
    ({'point': (float('nan'), 0.0, 0.078)}, 'ignored as not finite'),
])
def test_unusable_frames_stop_the_run_with_what_came(rig, tmp_path, capsys, tracker, message):
    bench = rig('driver').ready(30.0)
    FakeTracker(bench.client.node, **tracker)
    out = tmp_path / 'lab.csv'
    with spinning(bench.executor):
        status = calibrate.main(['--grid', '1x3', '--samples', '5', '--timeout', '2', '--out',
                                 str(out), '--yaml', str(tmp_path / 'lab.yaml'), '--via',
                                 'joints'])
    err = capsys.readouterr().err
    assert status == 1 and message in err, err
    if 'frame' in tracker:
        assert "ignored in frame(s) ['polaris']" in err
    assert out.read_text().splitlines()[-1] == 'q1,q2,s,x,y,z'    # the header, no pose
    assert not (tmp_path / 'lab.yaml').exists()


def test_a_tracker_that_stops_mid_run_keeps_what_was_recorded(rig, tmp_path, capsys):
    bench = rig('driver').ready(30.0)
    # No dither: what is judged is the CSV as the run goes and resumes (the dither: elsewhere).
    FakeTracker(bench.client.node, point=(0.001, 0.0005, 0.077), stop_at_q2=0.050)
    out = tmp_path / 'lab.csv'
    with spinning(bench.executor):
        status = calibrate.main(['--grid', '1x3', '--samples', '5', '--timeout', '2', '--out',
                                 str(out), '--yaml', str(tmp_path / 'lab.yaml'), '--via',
                                 'joints', '--dither-amplitude', '0'])
    captured = capsys.readouterr()
    assert status == 1 and 'the tracker stopped' in captured.err, captured.err
    assert '[ 2/3] q1 =  +0.000 mm, q2 = 35.000 mm' in captured.out
    data = load_csv(out)
    assert len(data) == 2 and (data.q2[0], data.s[0], data.x[0]) == (0.020, 0.078, 0.001)
    assert not (tmp_path / 'lab.yaml').exists()
    # --resume takes up the run where it stopped: the poses it holds are not measured again.
    FakeTracker(bench.client.node, point=(0.002, 0.0005, 0.076))
    with spinning(bench.executor):
        status = calibrate.main(['--grid', '1x3', '--samples', '5', '--timeout', '2',
                                 '--resume', str(out), '--yaml', str(tmp_path / 'lab.yaml'),
                                 '--via', 'joints', '--folds', '0', '--dither-amplitude', '0'])
    captured = capsys.readouterr()
    assert 'resuming' in captured.out and 'it holds 2 poses; 1 configurations to go' in \
        captured.out, captured.out
    assert '[ 3/3] q1 =  +0.000 mm, q2 = 50.000 mm' in captured.out
    data = load_csv(out)
    assert [(q2, x) for q2, x in zip(data.q2, data.x)] == [
        (0.020, 0.001), (0.035, 0.001), (0.050, 0.002)]
    assert out.read_text().count('q1,q2,s,x,y,z') == 1        # one header: appended
    assert status == 0 and (tmp_path / 'lab.yaml').exists()   # fitted from all three


def test_goals_need_the_trajectory_node(rig, tmp_path, capsys):
    bench = rig('driver').ready(30.0)
    FakeTracker(bench.client.node, point=(0.001, 0.0005, 0.077))
    with spinning(bench.executor):
        status = calibrate.main(['--grid', '1x3', '--samples', '5', '--timeout', '2', '--out',
                                 str(tmp_path / 'lab.csv'), '--yaml', str(tmp_path / 'lab.yaml')])
    err = capsys.readouterr().err
    # Said before a first goal is sent (one sent before the match would be lost to discovery).
    assert status == 1 and 'nothing subscribes tip_goal within 2 s: is crossstrip_trajectory ' \
        'running?' in err, err


def test_goals_in_closed_loop_are_refused(rig, tmp_path, capsys):
    closed = rig('system', parameters={'closed_loop': True, 'tracker_seed': 3}).ready(30.0)
    with spinning(closed.executor):
        status = calibrate.main(['--grid', '1x3', '--samples', '5', '--out',
                                 str(tmp_path / 'closed.csv'), '--yaml',
                                 str(tmp_path / 'closed.yaml')])
    err = capsys.readouterr().err
    assert status == 1 and 'the trajectory node runs in closed loop: calibrate measures the ' \
        'open loop (set its closed_loop false for the run)' in err, err
    assert not (tmp_path / 'closed.yaml').exists()


@pytest.mark.parametrize('arguments, message', [
    (['--grid', '5by7'], "grid '5by7': expected 'paper' or N1xN2"),
    (['--random', '-1'], '--random must be >= 0, got -1'),
    (['--folds', '-2'], '--folds must be >= 0, got -2'),
    (['--dither-amplitude', 'nan'], '--dither-amplitude must be >= 0, got nan'),
    (['--grid', '1x1', '--q1-limits', '-0.004', '-0.0035'],
     'no configuration lies a dither amplitude above the q1 limit'),
    (['--grid', '2x2'], '2 configurations (after the 2 left out) are too few to fit the '
                        "paper's 5 parameters: at least 3 tips"),
    (['--resume', 'MISSING'], '--resume: /nonexistent/lab.csv: cannot read'),
    (['--resume', 'a.csv', '--out', 'b.csv'],
     '--resume a.csv adds to that CSV: --out b.csv would be another (leave --out out)'),
])
def test_bad_arguments_exit_2_without_ros(capsys, arguments, message):
    if arguments == ['--resume', 'MISSING']:
        arguments = ['--resume', '/nonexistent/lab.csv']
    with pytest.raises(SystemExit) as stop:
        calibrate.main(arguments)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
