"""Numeric references for the kinematics tests."""

import numpy as np


def numeric_jacobian(model, q1, q2, h1=1e-7, h2=1e-6):
    """Return the tip Jacobian of a model by central differences, (2, 2) like tip_jacobian."""
    return np.column_stack((
        (model.tip(q1 + h1, q2) - model.tip(q1 - h1, q2)) / (2 * h1),
        (model.tip(q1, q2 + h2) - model.tip(q1, q2 - h2)) / (2 * h2)))
