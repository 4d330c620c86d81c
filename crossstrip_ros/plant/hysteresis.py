"""Rate-independent hysteresis: play operators and their weighted sum (Prandtl-Ishlinskii)."""

import numpy as np


class PlayOperators:
    """
    A Prandtl-Ishlinskii sum of play (backlash) operators.

    Each operator i follows its input u only once u has moved more than r_i away:
    y_i <- max(u - r_i, min(u + r_i, y_i)). The output is sum w_i y_i with sum w_i = 1, so
    it lags the input by up to sum w_i r_i, on the side it came from. The memory is wiped by
    any excursion of at least r_i each way: after it, y_i depends only on the last direction.

    Parameters
    ----------
    thresholds : sequence of float
        r_i >= 0, in the input's unit.
    weights : sequence of float
        w_i >= 0, summing to 1.
    start : float
        The input the operators start relaxed at (y_i = start).

    """

    def __init__(self, thresholds, weights, start=0.0):
        self.thresholds = np.asarray(thresholds, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        if self.thresholds.shape != self.weights.shape or np.any(self.thresholds < 0.0) \
                or np.any(self.weights < 0.0) or not np.isclose(self.weights.sum(), 1.0):
            raise ValueError('play operators need as many weights (>= 0, summing to 1) as '
                             'thresholds (>= 0)')
        self.states = np.full(self.thresholds.shape, float(start))

    def update(self, value):
        """Move the input to ``value``; return the output."""
        self.states = np.clip(self.states, value - self.thresholds, value + self.thresholds)
        return self.output

    @property
    def output(self):
        """Return sum w_i y_i."""
        return float(self.weights @ self.states)
