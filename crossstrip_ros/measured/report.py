"""Model error of measured poses, as the paper reports it (tip error, Figs. 8 and 9)."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoseError:
    """One pose: its joints, the measured and model tips, and the errors (m)."""

    q1: float
    q2: float
    measured_tip: tuple        # (x, y, z)
    model_tip: tuple           # (x, z), in the measurement frame
    tip_error: float           # 3-D distance, out-of-plane included
    out_of_plane: float        # largest |y| of the pose's points
    in_plane_error: float      # the tip's distance in the bending plane (x, z)


def model_points(model, q1, q2, s):
    """Return the model's (x, z) at the marks s (stretched with the centreline)."""
    stretch = float(model.centreline_length(q1)) / model.length
    length = float(model.centreline_length(q1))
    points = model.backbone_at(q1, q2, np.minimum(np.asarray(s) * stretch, length))
    return points[:, :2]


def evaluate(model, data):
    """Return a PoseError per pose; the tip is the pose's point of largest s."""
    errors = []
    for q1, q2, rows in data.poses():
        tip = rows[-1]
        x, z = model_points(model, q1, q2, [data.s[tip]])[0]
        measured = (float(data.x[tip]), float(data.y[tip]), float(data.z[tip]))
        distance = float(np.sqrt((measured[0] - x) ** 2 + measured[1] ** 2
                                 + (measured[2] - z) ** 2))
        errors.append(PoseError(q1, q2, measured, (float(x), float(z)), distance,
                                float(np.max(np.abs(data.y[rows]))),
                                float(np.hypot(measured[0] - x, measured[2] - z))))
    return errors


Q2_DECIMALS = 4        # of a metre: the per-q2 rows of the report, 0.1 mm apart


def summarize(errors, length):
    """Return the report's numbers: mean/worst tip error and the per-q2 curves (m and % of L)."""
    tip = np.array([e.tip_error for e in errors])
    in_plane = np.array([e.in_plane_error for e in errors])

    # Measured joints differ from their grid's by a count or so: one row per 0.1 mm of q2.
    def q2_bin(e):
        return round(e.q2, Q2_DECIMALS)

    q2_values = sorted({q2_bin(e) for e in errors})
    per_q2 = [(q2, float(np.mean([e.tip_error for e in errors if q2_bin(e) == q2])),
               float(np.max([e.out_of_plane for e in errors if q2_bin(e) == q2])))
              for q2 in q2_values]
    return {
        'poses': len(errors),
        'mean_tip_error': float(tip.mean()),
        'worst_tip_error': float(tip.max()),
        'mean_tip_error_percent': float(100.0 * tip.mean() / length),
        'worst_tip_error_percent': float(100.0 * tip.max() / length),
        'mean_in_plane_error': float(in_plane.mean()),
        'worst_in_plane_error': float(in_plane.max()),
        'per_q2': [(q2, mean, 100.0 * mean / length, out, 100.0 * out / length)
                   for q2, mean, out in per_q2],
    }


def format_report(errors, summary, length, title='Model error'):
    """Return the report as text (mm and % of L, as in the paper)."""
    lines = [f'{title}: {summary["poses"]} poses, L = {length * 1e3:g} mm',
             f'{"q2 [mm]":>8} {"q1 [mm]":>8} {"tip error [mm]":>15} {"% of L":>7} '
             f'{"out of plane [mm]":>18}']
    for e in errors:
        lines.append(f'{e.q2 * 1e3:8.2f} {e.q1 * 1e3:8.2f} {e.tip_error * 1e3:15.3f} '
                     f'{100.0 * e.tip_error / length:7.2f} {e.out_of_plane * 1e3:18.3f}')
    lines.append(f'tip error: mean {summary["mean_tip_error"] * 1e3:.3f} mm '
                 f'({summary["mean_tip_error_percent"]:.2f} % of L), worst '
                 f'{summary["worst_tip_error"] * 1e3:.3f} mm '
                 f'({summary["worst_tip_error_percent"]:.2f} % of L)')
    lines.append(f'in-plane tip error (x, z): mean {summary["mean_in_plane_error"] * 1e3:.3f} '
                 f'mm, worst {summary["worst_in_plane_error"] * 1e3:.3f} mm')
    lines.append('per q2 (Fig. 8: mean tip error; Fig. 9: largest out-of-plane distance):')
    for q2, mean, mean_percent, out, out_percent in summary['per_q2']:
        lines.append(f'  q2 = {q2 * 1e3:6.2f} mm: mean tip error {mean * 1e3:7.3f} mm '
                     f'({mean_percent:5.2f} % of L), out of plane {out * 1e3:7.3f} mm '
                     f'({out_percent:5.2f} % of L)')
    return '\n'.join(lines)
