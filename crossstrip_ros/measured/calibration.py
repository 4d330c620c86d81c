"""
Least-squares calibration of the model to measured shapes.

Fitted: the effective strip offset d (the sheath_inner_diameter of eq. 4), offsets of q1 and q2,
an in-plane rotation of the base (tracker frame to model frame), and the length-change
coefficient epsilon (centreline L + epsilon q1; 0 is the paper's model). Residuals are the
in-plane (x, z) differences at every measured point; the solver is scipy's Levenberg-Marquardt
(``scipy.optimize.least_squares``, an optional dependency of this offline tool, like
matplotlib for the figures), and the uncertainties are the standard errors from the covariance
s^2 (J^T J)^-1 at the solution.
"""

from dataclasses import dataclass

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.report import evaluate, model_points
import numpy as np

PARAMETERS = ('sheath_inner_diameter', 'q1_offset', 'q2_offset', 'base_rotation',
              'length_change')
# Typical sizes, so that the solver steps each parameter on its own scale.
_SCALES = {'sheath_inner_diameter': 1e-3, 'q1_offset': 1e-3, 'q2_offset': 1e-3,
           'base_rotation': 1e-2, 'length_change': 0.1}


@dataclass(frozen=True)
class Calibration:
    """The fit: values, standard errors, and the model error before and after."""

    values: dict
    uncertainties: dict
    length: float
    rms_before: float
    rms_after: float
    tip_mean_before: float
    tip_mean_after: float
    tip_worst_before: float
    tip_worst_after: float
    iterations: int

    def model(self):
        """Return the calibrated CrossStripModel."""
        return _model(self.length, self.values)


def _model(length, values):
    return CrossStripModel(length, values['sheath_inner_diameter'], values['length_change'],
                           values['q1_offset'], values['q2_offset'], values['base_rotation'])


def _residuals(data, length, values, poses):
    model = _model(length, values)
    out = []
    for q1, q2, rows in poses:
        points = model_points(model, q1, q2, data.s[rows])
        out.append(points[:, 0] - data.x[rows])
        out.append(points[:, 1] - data.z[rows])
    return np.concatenate(out)


def calibrate(data, length=0.078, sheath_inner_diameter=0.004, fit=PARAMETERS):
    """
    Fit the parameters in ``fit`` (the others stay at the paper's values).

    Raises ImportError with a clear message when scipy is not installed.
    """
    try:
        from scipy.optimize import least_squares
    except ImportError:
        raise ImportError('the calibration needs scipy (pip install scipy)') from None
    values = {'sheath_inner_diameter': sheath_inner_diameter, 'q1_offset': 0.0,
              'q2_offset': 0.0, 'base_rotation': 0.0, 'length_change': 0.0}
    unknown = [name for name in fit if name not in values]
    if unknown:
        raise ValueError(f'unknown calibration parameters {unknown} (known: {PARAMETERS})')
    poses = data.poses()
    before = dict(values)

    def residuals(vector):
        trial = dict(values, **dict(zip(fit, vector)))
        try:
            return _residuals(data, length, trial, poses)
        except ValueError:        # outside the model's domain: as far off as it gets
            return np.full(2 * len(data), length)

    start = np.array([values[name] for name in fit], dtype=float)
    solution = least_squares(residuals, start, method='lm', jac='3-point',
                             x_scale=np.array([_SCALES[name] for name in fit]),
                             xtol=1e-12, ftol=1e-12)
    fitted = dict(values, **dict(zip(fit, solution.x.tolist())))
    r = solution.fun
    cost = float(r @ r)
    dof = max(len(r) - len(fit), 1)
    covariance = np.linalg.pinv(solution.jac.T @ solution.jac) * (cost / dof)
    uncertainties = {name: float(np.sqrt(max(covariance[i, i], 0.0)))
                     for i, name in enumerate(fit)}
    r_before = _residuals(data, length, before, poses)
    tips_before = [e.tip_error for e in evaluate(_model(length, before), data)]
    tips_after = [e.tip_error for e in evaluate(_model(length, fitted), data)]
    return Calibration(fitted, uncertainties, length,
                       float(np.sqrt(np.mean(r_before ** 2))), float(np.sqrt(cost / len(r))),
                       float(np.mean(tips_before)), float(np.mean(tips_after)),
                       float(np.max(tips_before)), float(np.max(tips_after)),
                       int(solution.nfev))


def format_calibration(result):
    """Return the fit as text: parameters with standard errors, errors before and after."""
    units = {'sheath_inner_diameter': ('mm', 1e3), 'q1_offset': ('mm', 1e3),
             'q2_offset': ('mm', 1e3), 'base_rotation': ('deg', 180.0 / np.pi),
             'length_change': ('', 1.0)}
    lines = [f'Calibration ({result.iterations} model evaluations):']
    for name, value in result.values.items():
        unit, factor = units[name]
        if name in result.uncertainties:
            lines.append(f'  {name:22s} {value * factor:10.4f} +/- '
                         f'{result.uncertainties[name] * factor:.4f} {unit}')
        else:
            lines.append(f'  {name:22s} {value * factor:10.4f} {unit} (fixed)')
    lines.append(f'  point rms error: {result.rms_before * 1e3:.3f} mm before, '
                 f'{result.rms_after * 1e3:.3f} mm after')
    lines.append(f'  tip error mean: {result.tip_mean_before * 1e3:.3f} mm before, '
                 f'{result.tip_mean_after * 1e3:.3f} mm after; worst '
                 f'{result.tip_worst_before * 1e3:.3f} mm before, '
                 f'{result.tip_worst_after * 1e3:.3f} mm after')
    return '\n'.join(lines)


def write_yaml(path, result):
    """Write the calibrated robot parameters as a ros__parameters file the nodes load."""
    import yaml

    values, u = result.values, result.uncertainties
    comments = ['# Calibrated by crossstrip_ros (least squares over every measured point).',
                '# Load with --ros-args --params-file this.yaml; merge into your own.']
    comments += [f'# {name}: {values[name]!r} +/- {u[name]!r}' for name in PARAMETERS
                 if name in u]
    robot = {'length': float(result.length)}
    robot.update({name: float(values[name]) for name in PARAMETERS})
    document = {'/**': {'ros__parameters': robot}}
    with open(path, 'w') as handle:
        handle.write('\n'.join(comments) + '\n')
        yaml.safe_dump(document, handle, default_flow_style=False, sort_keys=False)
    return path
