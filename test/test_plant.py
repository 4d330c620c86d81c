"""The physical robot and the tracker (no ROS): each error source against a hand-derived value."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.plant import IdealRobot, PhysicalRobot, PlantParameters
from crossstrip_ros.plant.hysteresis import PlayOperators
from crossstrip_ros.plant.tracker import SlideLink, Tracker
from crossstrip_ros.resources import shared_file
from crossstrip_ros.trajectory.dither import plan_dither
import numpy as np
import pytest

MODEL = CrossStripModel()
# Every error source switched off: the plant must then be the paper's model.
EXACT = PlantParameters(strip_offset=0.004, length_change=0.0, q1_offset=0.0, q2_offset=0.0,
                        friction_thresholds=(0.0,), friction_weights=(1.0,), disc_drag=0.0,
                        contact_loss=0.0, base_rotation=0.0, base_tilt=0.0, out_of_plane=0.0)


def travel(robot, start, end, steps=40):
    """Move the plant along a straight joint path, as the slides would."""
    for t in np.linspace(0.0, 1.0, steps)[1:]:
        robot.update(start[0] + (end[0] - start[0]) * t, start[1] + (end[1] - start[1]) * t)


def reach(start, target, dither, parameters=PlantParameters()):
    """Return the tip after reaching ``target`` from ``start``, with or without the dither."""
    robot = PhysicalRobot(parameters, *start)
    travel(robot, start, target)
    here = target
    if dither:
        for point in plan_dither(*target):
            travel(robot, here, tuple(point), 20)
            here = tuple(point)
    return robot.tip()


def test_play_operator_follows_only_beyond_its_threshold():
    play = PlayOperators([0.1], [1.0], start=0.0)
    assert play.update(0.05) == 0.0          # inside the play: no motion
    assert play.update(0.3) == pytest.approx(0.2)
    assert play.update(0.25) == pytest.approx(0.2)   # reversed, still inside
    assert play.update(0.0) == pytest.approx(0.1)
    both = PlayOperators([0.0, 0.2], [0.5, 0.5])
    assert both.update(1.0) == pytest.approx(0.5 * 1.0 + 0.5 * 0.8)
    with pytest.raises(ValueError, match='summing to 1'):
        PlayOperators([0.1, 0.2], [0.5, 0.6])


@pytest.mark.parametrize('q1, q2', [(0.004, 0.050), (-0.003, 0.020), (0.002, 0.035)])
def test_without_error_sources_the_plant_is_the_model(q1, q2):
    robot = PhysicalRobot(EXACT, q1, q2)
    tip, model = robot.tip(), MODEL.tip(q1, q2)
    assert math.hypot(tip[0] - model[0], tip[2] - model[1]) < 2e-6 and tip[1] == 0.0
    ideal = IdealRobot()
    ideal.update(q1, q2)
    assert np.allclose(ideal.tip(), [model[0], 0.0, model[1]], atol=1e-9)


def test_friction_makes_the_pose_depend_on_the_approach_and_the_dither_wipes_it():
    target = (0.0, 0.030)
    below, above = (reach((-0.002, 0.030), target, dither) for dither in (False, True)), \
        (reach((0.002, 0.030), target, dither) for dither in (False, True))
    (below_plain, below_dither), (above_plain, above_dither) = below, above
    # Without the dither section 2's share differs by twice the mean play, 2 sum w_i r_i =
    # 69 um of strip: millimetres at the tip.
    assert np.linalg.norm(below_plain - above_plain) > 0.002
    # A +/-1 mm dither moves section 2's share by (l2/L) 1 mm = 0.6 mm, more than every
    # threshold (0.065 mm at most): each operator ends on the side of the last move.
    assert np.linalg.norm(below_dither - above_dither) < 1e-9


def test_disc_drag_survives_the_dither():
    target = (0.002, 0.035)
    from_below = reach((0.002, 0.030), target, True)
    from_above = reach((0.002, 0.040), target, True)
    assert 0.0003 < np.linalg.norm(from_below - from_above) < 0.003


def test_length_change_with_q1():
    parameters = PlantParameters()
    s, _ = PhysicalRobot(parameters, 0.004, 0.030).backbone()
    assert s[-1] == pytest.approx(0.078 + 0.35 * (0.004 - 0.0002))


def test_out_of_plane_motion_grows_toward_small_q2_and_needs_curvature():
    parameters = PlantParameters(base_tilt=0.0)
    out = [abs(PhysicalRobot(parameters, 0.004, q2).tip()[1]) for q2 in (0.020, 0.035, 0.050)]
    assert out[0] > 2.5 * out[1] > 2.5 * 2.0 * out[2] > 0.0
    # Straight (q1 at its offset): no curvature, so no out-of-plane bending.
    assert PhysicalRobot(parameters, 0.0002, 0.020).tip()[1] == 0.0


def test_marks_stretch_with_the_centreline():
    robot = PhysicalRobot(EXACT, 0.0, 0.030)
    marks = robot.marks([0.0, 0.039, 0.078])
    assert np.allclose(marks, [[0, 0, 0], [0, 0, 0.039], [0, 0, 0.078]], atol=1e-12)


def test_shipped_plant_yaml_is_the_defaults_and_bad_files_name_the_parameter(tmp_path):
    assert PlantParameters.from_yaml(shared_file('config/plant.yaml')) == PlantParameters()
    bad = tmp_path / 'plant.yaml'
    bad.write_text('friction: 0.1\n')
    with pytest.raises(ValueError, match=r"unknown plant parameters \['friction'\]"):
        PlantParameters.from_yaml(bad)
    bad.write_text('base_tilt: .nan\n')
    with pytest.raises(ValueError, match='base_tilt'):
        PlantParameters.from_yaml(bad)


def test_tracker_noise_rms_and_latency():
    tracker = Tracker(lambda: (0.01, 0.0, 0.07), rate=60.0, noise=0.00025, latency=0.02,
                      seed=4)
    for frame in range(3000):
        tracker.acquire(frame / 60.0)
    frames = tracker.due(2999 / 60.0 + 0.02)
    assert len(frames) == 3000 and frames[0][0] == 0.0
    points = np.array([point for _, point in frames])
    rms = np.sqrt(np.mean(np.sum((points - [0.01, 0.0, 0.07]) ** 2, axis=1)))
    assert rms == pytest.approx(0.00025, rel=0.05)
    late = Tracker(lambda: (0.0, 0.0, 0.078), latency=0.02, seed=1)
    late.acquire(1.0)
    assert late.due(1.019) == [] and len(late.due(1.020)) == 1


def test_slide_link_feeds_the_plant_the_slides_true_positions():
    class Slide:
        slide_position = 0

    q1, q2 = Slide(), Slide()
    link = SlideLink(IdealRobot(), [q1, q2], [1e6, 1e6], [0.0, 0.035])
    q1.slide_position, q2.slide_position = 4000, -15000
    link(None)
    assert (link.plant.q1, link.plant.q2) == pytest.approx((0.004, 0.020))
    assert np.allclose(link.tip(), [*MODEL.tip(0.004, 0.020)[:1], 0.0,
                                    *MODEL.tip(0.004, 0.020)[1:]])
