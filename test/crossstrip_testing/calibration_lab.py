"""
Calibration on plants of different structure, without ROS: data taken as goals are executed.

The goal executor drives a physical plant (:class:`~crossstrip_testing.plant_loop.PlantLoop`)
in open loop: IK goal, straight path, dither, settle. A pose is the plant's joints after the
goal and the mean of 30 noisy tracker frames; the calibrated model is then judged by the true
in-plane error of random reachable goals executed the same way.
"""

from crossstrip_ros.clients.grid import configurations, dithered_from_below, PAPER_Q1, \
    PAPER_Q2, random_configurations
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.data import from_rows
from crossstrip_ros.plant import PlantParameters
from crossstrip_ros.trajectory import Settings
from crossstrip_testing.plant_loop import PlantLoop, reachable_goals
import numpy as np

NOMINAL = CrossStripModel()
OPEN_LOOP = Settings(closed_loop=False)
FRAMES = 30

# Plants that differ in structure, not only in parameters.
PLANTS = {
    # The testbed's own: curvature lost at the disc (exponential), light friction, out of plane.
    'testbed': PlantParameters(),
    # A bell-shaped loss at the disc, strips stiffer toward the base, more friction, the base
    # turned the other way and tilted more.
    'tapered': PlantParameters(
        strip_offset=0.0043, length_change=0.2, q1_offset=-0.0003, q2_offset=0.0005,
        friction_thresholds=(0.00003, 0.00007, 0.00012), contact_loss=0.25,
        contact_length=0.006, contact_shape='gaussian', stiffness_taper=0.3,
        base_rotation=-0.03, base_tilt=0.01, out_of_plane=0.03),
    # Arcs at the disc, strips stiffer toward the tip, strong friction (its bias, 0.11 mm of
    # strip, bends the sections unequally; the widest play, 0.18 mm, is still wiped by the
    # dither's +/-1 mm wherever section 2 is 36 % of the robot), a heavy disc drag and more
    # out-of-plane motion.
    'sticky': PlantParameters(
        strip_offset=0.0048, length_change=0.5, q1_offset=0.0004, q2_offset=-0.0015,
        friction_thresholds=(0.00005, 0.0001, 0.00018), friction_weights=(0.3, 0.4, 0.3),
        disc_drag=0.06, contact_loss=0.0, stiffness_taper=-0.25, base_rotation=0.06,
        base_tilt=0.004, out_of_plane=0.1),
}


def calibration_configurations(random=40, seed=7):
    """
    Return the paper's 35 configurations and ``random`` more, as ``calibrate`` takes them.

    Those the dither cannot end pushing q1 in (q1 under -3 mm) are left out.
    """
    return dithered_from_below(configurations(PAPER_Q1, PAPER_Q2)
                               + random_configurations(random, seed=seed))


def take_poses(plant, model=NOMINAL, poses=None, seed=1):
    """Reach each configuration as a goal of ``model``'s tip; return the Measurements."""
    loop = PlantLoop(OPEN_LOOP, plant, model=model, seed=seed)
    rows = []
    for q1, q2 in poses if poses is not None else calibration_configurations():
        x, z = (float(v) for v in model.tip(q1, q2))
        if loop.run(x, z, frames=False).state != 'succeeded':
            continue
        tip = np.mean([loop.frame() for _ in range(FRAMES)], axis=0)
        rows.append((loop.robot.q1, loop.robot.q2, model.length, *tip))
    return from_rows(rows)


def evaluation_goals(plant, models, count=30, seed=11):
    """Return goals the plant and every model reach (the plant's tips at random joints)."""
    return reachable_goals(count, plant, seed, models)


def open_loop_error(plant, model, goals, seed=2):
    """Return the mean true in-plane error (m) of the goals executed with ``model``."""
    loop = PlantLoop(OPEN_LOOP, plant, model=model, seed=seed)
    errors = []
    for x, z in goals:
        end = loop.run(x, z, frames=False)
        assert end.state == 'succeeded', (x, z, end)
        errors.append(loop.true_error(x, z))
    return float(np.mean(errors))
