"""
Least-squares calibration of the model to measured shapes.

Fitted by default (``PAPER_FIT``): the effective strip offset d (the sheath_inner_diameter of
eq. 4), offsets of q1 and q2, an in-plane rotation of the base (tracker frame to model frame),
and the length-change coefficient epsilon (centreline L + epsilon q1; 0 is the paper's model).
The refined sections may add the friction's bias and the curvature lost at the disc
(:mod:`~crossstrip_ros.kinematics.sections`); :func:`select` chooses among such parameter sets
by the error on poses held out of the fit. Residuals are the in-plane (x, z) differences at
every measured point; the solver is scipy's ``least_squares`` (an optional dependency of this
offline tool, like matplotlib for the figures), and the uncertainties are the standard errors
from the covariance s^2 (J^T J)^-1 at the solution.
"""

from dataclasses import dataclass

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.report import evaluate, model_points
import numpy as np

PAPER_FIT = ('sheath_inner_diameter', 'q1_offset', 'q2_offset', 'base_rotation',
             'length_change')
PARAMETERS = PAPER_FIT + ('friction_bias', 'contact_loss')
# The parameter sets :func:`select` compares, simplest first (a tie keeps the simpler).
CANDIDATES = (PAPER_FIT, PAPER_FIT + ('friction_bias',), PAPER_FIT + ('contact_loss',),
              PARAMETERS)
# Typical sizes, so that the solver steps each parameter on its own scale.
_SCALES = {'sheath_inner_diameter': 1e-3, 'q1_offset': 1e-3, 'q2_offset': 1e-3,
           'base_rotation': 1e-2, 'length_change': 0.1, 'friction_bias': 1e-5,
           'contact_loss': 0.1}
_BOUNDS = {'contact_loss': (0.0, 0.95)}
UNITS = {'sheath_inner_diameter': ('mm', 1e3), 'q1_offset': ('mm', 1e3), 'q2_offset': ('mm', 1e3),
         'base_rotation': ('deg', 180.0 / np.pi), 'length_change': ('', 1.0),
         'friction_bias': ('um', 1e6), 'contact_loss': ('', 1.0)}
# A parameter is said not pinned down when its standard error exceeds this share of its
# value, or its correlation with another fitted one exceeds CORRELATED.
LOOSE = 0.5
CORRELATED = 0.98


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
    contact_length: float = 0.004
    warnings: tuple = ()

    def model(self):
        """Return the calibrated CrossStripModel."""
        return _model(self.length, self.values, self.contact_length)


def _model(length, values, contact_length=0.004):
    return CrossStripModel(length, values['sheath_inner_diameter'], values['length_change'],
                           values['q1_offset'], values['q2_offset'], values['base_rotation'],
                           values['friction_bias'], values['contact_loss'], contact_length)


def _residuals(data, length, values, poses, contact_length=0.004):
    model = _model(length, values, contact_length)
    # The tips (s = L: where a tip-only tracker's rows are) in one call; marks pose by pose.
    tips = data.s >= length * (1.0 - 1e-12)
    x, z = np.empty(len(data)), np.empty(len(data))
    if tips.any():
        x[tips], z[tips] = model.tip(data.q1[tips], data.q2[tips]).T
    for q1, q2, rows in poses:
        marks = rows[~tips[rows]]
        if len(marks):
            x[marks], z[marks] = model_points(model, q1, q2, data.s[marks]).T
    order = np.concatenate([rows for _, _, rows in poses])
    return np.concatenate([(x - data.x)[order], (z - data.z)[order]])


def calibrate(data, length=0.078, sheath_inner_diameter=0.004, fit=PAPER_FIT,
              contact_length=0.004):
    """
    Fit the parameters in ``fit`` (the others stay at the paper's values).

    Raises ImportError with a clear message when scipy is not installed.
    """
    try:
        from scipy.optimize import least_squares
    except ImportError:
        raise ImportError('the calibration needs scipy (pip install scipy)') from None
    values = {'sheath_inner_diameter': sheath_inner_diameter, 'q1_offset': 0.0,
              'q2_offset': 0.0, 'base_rotation': 0.0, 'length_change': 0.0,
              'friction_bias': 0.0, 'contact_loss': 0.0}
    unknown = [name for name in fit if name not in values]
    if unknown:
        raise ValueError(f'unknown calibration parameters {unknown} (known: {PARAMETERS})')
    poses = data.poses()
    # Two residuals (x, z) per measured point: fewer than the parameters pin nothing down
    # (scipy's 'lm' refuses them; 'trf' returns an answer that means nothing).
    if 2 * len(data) < len(fit):
        raise ValueError(f'{len(poses)} poses ({len(data)} measured points, {2 * len(data)} '
                         f'coordinates) are too few to fit {len(fit)} parameters '
                         f'({", ".join(fit)}): measure at least {(len(fit) + 1) // 2} points')
    before = dict(values)

    def residuals(vector):
        trial = dict(values, **dict(zip(fit, vector)))
        try:
            return _residuals(data, length, trial, poses, contact_length)
        except ValueError:        # outside the model's domain: as far off as it gets
            return np.full(2 * len(data), length)

    start = np.array([values[name] for name in fit], dtype=float)
    scales = np.array([_SCALES[name] for name in fit])
    if any(name in _BOUNDS for name in fit):
        low, high = zip(*(_BOUNDS.get(name, (-np.inf, np.inf)) for name in fit))
        solution = least_squares(residuals, start, method='trf', jac='3-point',
                                 bounds=(low, high), x_scale=scales, xtol=1e-12, ftol=1e-12)
    else:
        solution = least_squares(residuals, start, method='lm', jac='3-point',
                                 x_scale=scales, xtol=1e-12, ftol=1e-12)
    fitted = dict(values, **dict(zip(fit, solution.x.tolist())))
    r = solution.fun
    cost = float(r @ r)
    dof = max(len(r) - len(fit), 1)
    covariance = np.linalg.pinv(solution.jac.T @ solution.jac) * (cost / dof)
    uncertainties = {name: float(np.sqrt(max(covariance[i, i], 0.0)))
                     for i, name in enumerate(fit)}
    r_before = _residuals(data, length, before, poses, contact_length)
    tips_before = [e.tip_error for e in evaluate(_model(length, before, contact_length), data)]
    tips_after = [e.tip_error for e in evaluate(_model(length, fitted, contact_length), data)]
    return Calibration(fitted, uncertainties, length,
                       float(np.sqrt(np.mean(r_before ** 2))), float(np.sqrt(cost / len(r))),
                       float(np.mean(tips_before)), float(np.mean(tips_after)),
                       float(np.max(tips_before)), float(np.max(tips_after)),
                       int(solution.nfev), contact_length,
                       _loose(fit, fitted, uncertainties, covariance))


def _loose(fit, values, uncertainties, covariance):
    """Return warnings about parameters the data cannot pin down."""
    warnings = []
    deviation = np.sqrt(np.maximum(np.diag(covariance), 1e-300))
    correlation = covariance / np.outer(deviation, deviation)
    for i, name in enumerate(fit):
        if uncertainties[name] > LOOSE * abs(values[name]):
            warnings.append(f'{name} is not pinned down: {values[name]:.4g} +/- '
                            f'{uncertainties[name]:.2g}')
        for j in range(i):
            if abs(correlation[i, j]) > CORRELATED:
                warnings.append(f'{name} and {fit[j]} are correlated ({correlation[i, j]:+.3f}):'
                                f' the data tell them apart poorly')
    return tuple(warnings)


@dataclass(frozen=True)
class Selection:
    """The parameter set chosen by held-out error, and the fit of it on all the data."""

    calibration: Calibration
    fit: tuple
    held_out: tuple          # (parameter set, mean held-out in-plane tip error m) per candidate
    folds: int


def _pose_subset(data, poses):
    rows = np.concatenate([rows for _, _, rows in poses])
    return type(data)(data.q1[rows], data.q2[rows], data.s[rows], data.x[rows], data.y[rows],
                      data.z[rows], data.source)


def held_out_error(data, fit, folds=5, length=0.078, sheath_inner_diameter=0.004,
                   contact_length=0.004, seed=0):
    """Return the mean in-plane tip error (m) over each pose, fitted with it held out (k-fold)."""
    poses = data.poses()
    if len(poses) < 2 * folds:
        raise ValueError(f'{len(poses)} poses are too few for {folds}-fold held-out errors '
                         f'(at least {2 * folds})')
    order = np.random.default_rng(seed).permutation(len(poses))
    errors = []
    for fold in range(folds):
        held = set(order[fold::folds].tolist())
        train = _pose_subset(data, [p for i, p in enumerate(poses) if i not in held])
        test = _pose_subset(data, [p for i, p in enumerate(poses) if i in held])
        model = calibrate(train, length, sheath_inner_diameter, fit, contact_length).model()
        errors += [e.in_plane_error for e in evaluate(model, test)]
    return float(np.mean(errors))


def select(data, candidates=CANDIDATES, folds=5, length=0.078, sheath_inner_diameter=0.004,
           contact_length=0.004):
    """
    Choose the parameter set whose fit predicts held-out poses best; fit it on all the data.

    Each candidate's error is the mean in-plane tip error of every pose, predicted by a fit
    without it (``folds``-fold). The fit's own residual never chooses: a richer set always
    fits the data it was fitted on at least as well. A richer set must beat a simpler one by
    more than 2 % to be chosen.
    """
    held_out = tuple((tuple(fit), held_out_error(data, fit, folds, length,
                                                 sheath_inner_diameter, contact_length))
                     for fit in candidates)
    best_fit, best = held_out[0]
    for fit, error in held_out[1:]:
        if error < 0.98 * best:
            best_fit, best = fit, error
    return Selection(calibrate(data, length, sheath_inner_diameter, best_fit, contact_length),
                     best_fit, held_out, folds)


def format_calibration(result):
    """Return the fit as text: parameters with standard errors, errors before and after."""
    lines = [f'Calibration ({result.iterations} model evaluations):']
    for name, value in result.values.items():
        unit, factor = UNITS[name]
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
    lines += [f'  warning: {warning}' for warning in result.warnings]
    return '\n'.join(lines)


def format_selection(selection):
    """Return the held-out errors of every candidate and the chosen fit as text."""
    lines = [f'Parameter sets, by the mean in-plane tip error of poses held out of the fit '
             f'({selection.folds}-fold):']
    for fit, error in selection.held_out:
        extra = [name for name in fit if name not in PAPER_FIT]
        label = "the paper's five" + (' + ' + ' + '.join(extra) if extra else '')
        mark = '  <- chosen' if tuple(fit) == tuple(selection.fit) else ''
        lines.append(f'  {label:48s} {error * 1e3:.3f} mm{mark}')
    return '\n'.join(lines) + '\n' + format_calibration(selection.calibration)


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
    robot['contact_length'] = float(result.contact_length)
    document = {'/**': {'ros__parameters': robot}}
    with open(path, 'w') as handle:
        handle.write('\n'.join(comments) + '\n')
        yaml.safe_dump(document, handle, default_flow_style=False, sort_keys=False)
    return path
