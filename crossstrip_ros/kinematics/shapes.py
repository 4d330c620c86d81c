"""
Backbone poses and RViz marker geometry from the model (no ROS messages here).

Conventions of the contract: poses lie in the x-z plane of ``crossstrip_base``; the orientation
at arc length s is a rotation about +y by the tangent angle phi(s), so its z axis is the
backbone tangent; quaternions are (x, y, z, w) as ROS messages order them.
"""

import numpy as np


def quaternion_about_y(phi):
    """Return (..., 4) quaternions (x, y, z, w) of rotations about +y by phi (rad)."""
    phi = np.asarray(phi, dtype=float)
    zero = np.zeros_like(phi)
    return np.stack((zero, np.sin(0.5 * phi), zero, np.cos(0.5 * phi)), axis=-1)


def poses(points):
    """Return (positions (n, 3) as x, y, z, quaternions (n, 4)) of backbone points (x, z, phi)."""
    points = np.asarray(points, dtype=float)
    positions = np.stack((points[:, 0], np.zeros(len(points)), points[:, 1]), axis=-1)
    return positions, quaternion_about_y(points[:, 2])


def disc_poses(model, q1, q2):
    """
    Return the (x, z, phi) of the crossover disc and of the tip disc, one row each.

    The crossover disc sits at arc length q2 - q2_offset, the tip disc at the end of the
    centreline, whose length a calibrated ``length_change`` makes depend on q1.
    """
    return model.backbone_at(q1, q2, [q2 - model.q2_offset, float(model.centreline_length(q1))])
