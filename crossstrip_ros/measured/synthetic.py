"""Synthetic measurements of a model robot: the paper's marks, noise, out-of-plane bending."""

from crossstrip_ros.measured.data import Measurements
import numpy as np

PAPER_MARKS = (0.0, 0.010, 0.020, 0.030, 0.040, 0.050, 0.060, 0.070)   # + the tip


def synthesize(model, q1_values, q2_values, noise=0.0, out_of_plane=0.0, seed=0,
               marks=PAPER_MARKS):
    """
    Return measurements of a model robot: the paper's 9 points per pose, with noise.

    Each pose gets the base, the marks and the tip (s = the model's nominal length, stretched
    with the centreline); positions (turned by the model's base rotation) get Gaussian
    noise of ``noise`` m on every coordinate, and bend out of the plane by up to
    ``out_of_plane`` m (growing along s, larger for small q2, as the paper saw).
    """
    rng = np.random.default_rng(seed)
    rows = []
    length = model.length
    for q2 in q2_values:
        for q1 in q1_values:
            s_nominal = np.array(list(marks) + [length])
            stretch = float(model.centreline_length(q1)) / length
            points = model.backbone_at(q1, q2, np.minimum(s_nominal * stretch,
                                                          model.centreline_length(q1)))
            x, z = points[:, 0], points[:, 1]
            bulge = out_of_plane * (s_nominal / length) ** 2 * (0.05 / max(q2, 1e-3)) \
                * rng.uniform(-1.0, 1.0)
            for s, xi, zi, yi in zip(s_nominal, x, z, bulge):
                noisy = np.array([xi, yi, zi]) + rng.normal(0.0, noise, 3) * (s > 0.0)
                rows.append((q1, q2, s, noisy[0], noisy[1], noisy[2]))
    columns = np.array(rows).T
    return Measurements(*columns, source='synthetic')
