"""
Least-squares calibration of the model to measured shapes.

Fitted: the effective strip offset d (the sheath_inner_diameter of eq. 4), offsets of q1 and q2,
an in-plane rotation of the base (tracker frame to model frame), and the length-change
coefficient epsilon (centreline L + epsilon q1; 0 is the paper's model). Residuals are the
in-plane (x, z) differences at every measured point; the solver is Levenberg-Marquardt with a
finite-difference Jacobian, and the uncertainties are the standard errors from the covariance
s^2 (J^T J)^-1 at the solution.
"""

from dataclasses import dataclass

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.report import evaluate, model_points
import numpy as np

PARAMETERS = ('sheath_inner_diameter', 'q1_offset', 'q2_offset', 'base_rotation',
              'length_change')
_STEPS = {'sheath_inner_diameter': 1e-7, 'q1_offset': 1e-8, 'q2_offset': 1e-7,
          'base_rotation': 1e-7, 'length_change': 1e-5}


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
                           values['q1_offset'], values['q2_offset'])


def _residuals(data, length, values, poses):
    model = _model(length, values)
    out = []
    for q1, q2, rows in poses:
        points = model_points(model, q1, q2, data.s[rows], values['base_rotation'])
        out.append(points[:, 0] - data.x[rows])
        out.append(points[:, 1] - data.z[rows])
    return np.concatenate(out)


def calibrate(data, length=0.078, sheath_inner_diameter=0.004, fit=PARAMETERS,
              iterations=50):
    """Fit the parameters in ``fit`` (the others stay at the paper's values)."""
    values = {'sheath_inner_diameter': sheath_inner_diameter, 'q1_offset': 0.0,
              'q2_offset': 0.0, 'base_rotation': 0.0, 'length_change': 0.0}
    unknown = [name for name in fit if name not in values]
    if unknown:
        raise ValueError(f'unknown calibration parameters {unknown} (known: {PARAMETERS})')
    poses = data.poses()
    before = dict(values)

    def residuals(vector):
        trial = dict(values, **dict(zip(fit, vector)))
        return _residuals(data, length, trial, poses)

    def jacobian(vector):
        columns = []
        for i, name in enumerate(fit):
            step = np.zeros(len(fit))
            step[i] = _STEPS[name]
            columns.append((residuals(vector + step) - residuals(vector - step))
                           / (2.0 * _STEPS[name]))
        return np.stack(columns, axis=1)

    vector = np.array([values[name] for name in fit], dtype=float)
    r = residuals(vector)
    cost = float(r @ r)
    damping = 1e-3
    done = 0
    for done in range(1, iterations + 1):
        jac = jacobian(vector)
        normal = jac.T @ jac
        gradient = jac.T @ r
        improved = False
        for _ in range(20):
            step = np.linalg.solve(normal + damping * np.diag(np.diag(normal)), -gradient)
            trial = vector + step
            try:
                r_trial = residuals(trial)
            except ValueError:                  # left the model's domain: smaller step
                damping *= 10.0
                continue
            cost_trial = float(r_trial @ r_trial)
            if cost_trial < cost:
                vector, r, damping, improved = trial, r_trial, damping / 3.0, True
                relative = (cost - cost_trial) / max(cost, 1e-300)
                cost = cost_trial
                break
            damping *= 10.0
        if not improved or relative < 1e-12:
            break
    fitted = dict(values, **dict(zip(fit, vector.tolist())))
    jac = jacobian(vector)
    dof = max(len(r) - len(fit), 1)
    covariance = np.linalg.pinv(jac.T @ jac) * (cost / dof)
    uncertainties = {name: float(np.sqrt(max(covariance[i, i], 0.0)))
                     for i, name in enumerate(fit)}
    r_before = _residuals(data, length, before, poses)
    tips_before = [e.tip_error for e in evaluate(_model(length, before), data)]
    tips_after = [e.tip_error for e in evaluate(_model(length, fitted), data,
                                                fitted['base_rotation'])]
    return Calibration(fitted, uncertainties, length,
                       float(np.sqrt(np.mean(r_before ** 2))), float(np.sqrt(cost / len(r))),
                       float(np.mean(tips_before)), float(np.mean(tips_after)),
                       float(np.max(tips_before)), float(np.max(tips_after)), done)


def format_calibration(result):
    """Return the fit as text: parameters with standard errors, errors before and after."""
    units = {'sheath_inner_diameter': ('mm', 1e3), 'q1_offset': ('mm', 1e3),
             'q2_offset': ('mm', 1e3), 'base_rotation': ('deg', 180.0 / np.pi),
             'length_change': ('', 1.0)}
    lines = [f'Calibration ({result.iterations} iterations):']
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
    values = result.values
    u = result.uncertainties
    lines = ['# Calibrated by crossstrip_ros model_report (least squares over every measured',
             '# point). Load with --ros-args --params-file this.yaml; merge into your own.']
    for name in PARAMETERS:
        if name in u:
            lines.append(f'# {name}: {values[name]!r} +/- {u[name]!r}')
    lines.append(f'# base_rotation (the tracker frame, not a robot parameter): '
                 f'{values["base_rotation"]!r} rad')
    lines += ['/**:', '  ros__parameters:', f'    length: {result.length!r}']
    for name in ('sheath_inner_diameter', 'length_change', 'q1_offset', 'q2_offset'):
        lines.append(f'    {name}: {float(values[name])!r}')
    with open(path, 'w') as handle:
        handle.write('\n'.join(lines) + '\n')
    return path
