"""The report's PNG figures (matplotlib, an optional dependency: import it only here)."""

import os

from crossstrip_ros.measured.report import model_points
import numpy as np


def pyplot_module():
    """Return matplotlib.pyplot on the Agg backend (raises ImportError without matplotlib)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    return pyplot


def shape_axes(pyplot, q2_values):
    """Return (figure, {q2: axis}): one x-z panel per crossover position, as in Fig. 7."""
    columns = min(4, len(q2_values))
    rows = int(np.ceil(len(q2_values) / columns))
    figure, axes = pyplot.subplots(rows, columns, figsize=(3.2 * columns, 3.4 * rows + 0.4),
                                   squeeze=False)
    for axis, q2 in zip(axes.flat, q2_values):
        axis.set_title(f'q2 = {q2 * 1e3:g} mm')
        axis.set_xlim(-55, 55)
        axis.set_ylim(0, 85)
        axis.set_aspect('equal')
        axis.set_xlabel('x (mm)')
        axis.set_ylabel('z (mm)')
    for axis in list(axes.flat)[len(q2_values):]:
        axis.axis('off')
    return figure, dict(zip(q2_values, axes.flat))


def finish_shapes(figure, panels, title):
    """Add the legend (from the first panel) and the title below and above the panels."""
    handles, labels = next(iter(panels.values())).get_legend_handles_labels()
    figure.legend(handles, labels, loc='lower center', ncol=max(len(labels), 1))
    figure.suptitle(title)
    figure.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))


def plot_report(model, data, errors, summary, directory, prefix='report'):
    """Write Figs. 7, 8 and 9 and the per-pose tip errors as PNGs; return their paths."""
    pyplot = pyplot_module()
    os.makedirs(directory, exist_ok=True)
    length = model.length
    paths = []
    poses = data.poses()
    q2_values = sorted({q2 for _, q2, _ in poses})
    figure, panels = shape_axes(pyplot, q2_values)
    q1_values = sorted({q1 for q1, _, _ in poses})
    colours = pyplot.cm.coolwarm(np.linspace(0.0, 1.0, max(len(q1_values), 2)))
    for q2, axis in panels.items():
        for q1, pose_q2, rows_of_pose in poses:
            if pose_q2 != q2:
                continue
            colour = colours[q1_values.index(q1)]
            shape = model_points(model, q1, q2, np.linspace(0.0, length, 60))
            axis.plot(shape[:, 0] * 1e3, shape[:, 1] * 1e3, color='black', linewidth=1.0)
            axis.plot(data.x[rows_of_pose] * 1e3, data.z[rows_of_pose] * 1e3, 'o', ms=3.5,
                      color=colour, label=f'q1 = {q1 * 1e3:g} mm')
    finish_shapes(figure, panels, 'Model shapes (black) and measured points (Fig. 7)')
    paths.append(_save(figure, pyplot, directory, f'{prefix}_fig7_shapes.png'))

    per_q2 = summary['per_q2']
    q2_mm = [row[0] * 1e3 for row in per_q2]
    for name, column, ylabel, title in (
            ('fig8_tip_error', 2, 'mean tip error (% of L)',
             'Model tip error, mean over q1, per crossover position (Fig. 8)'),
            ('fig9_out_of_plane', 4, 'max out-of-plane distance (% of L)',
             'Largest out-of-plane distance per crossover position (Fig. 9)')):
        figure, axis = pyplot.subplots(figsize=(5.5, 3.6))
        axis.bar(q2_mm, [row[column] for row in per_q2], width=3.0, color='tab:blue')
        if column == 2:
            axis.axhline(summary['mean_tip_error_percent'], color='black', linestyle='--',
                         label='overall mean')
            axis.legend()
        axis.set_xlabel('q2: crossover disc location (mm)')
        axis.set_ylabel(ylabel)
        axis.set_title(title, fontsize=9)
        paths.append(_save(figure, pyplot, directory, f'{prefix}_{name}.png'))

    figure, axis = pyplot.subplots(figsize=(5.5, 3.6))
    for q1 in q1_values:
        picked = [e for e in errors if e.q1 == q1]
        axis.plot([e.q2 * 1e3 for e in picked], [100.0 * e.tip_error / length for e in picked],
                  'o-', color=colours[q1_values.index(q1)], label=f'q1 = {q1 * 1e3:g} mm')
    axis.set_xlabel('q2 (mm)')
    axis.set_ylabel('tip error (% of L)')
    axis.legend(fontsize=7)
    axis.set_title('Tip error per pose', fontsize=9)
    paths.append(_save(figure, pyplot, directory, f'{prefix}_tip_error_per_pose.png'))
    return paths


def plot_workspace(model, q1_limits, q2_limits, path, backbones=(9, 7)):
    """Draw the workspace like the paper's Fig. 4: sampled backbones and the reachable tips."""
    pyplot = pyplot_module()
    figure, axis = pyplot.subplots(figsize=(6.0, 4.6))
    for q1 in np.linspace(*q1_limits, backbones[0]):
        for q2 in np.linspace(*q2_limits, backbones[1]):
            points = model.backbone(q1, q2, 60)
            axis.plot(points[:, 0] * 1e3, points[:, 1] * 1e3, color='0.6', linewidth=0.6)
    _, _, tips = model.workspace(q1_limits, q2_limits, 161, 121)
    axis.plot(tips[..., 0].ravel() * 1e3, tips[..., 1].ravel() * 1e3, '.', ms=1.0,
              color='tab:red', label='tip')
    axis.set_aspect('equal')
    axis.set_xlabel('x (mm)')
    axis.set_ylabel('z (mm)')
    axis.set_title(f'Workspace: q1 in [{q1_limits[0] * 1e3:g}, {q1_limits[1] * 1e3:g}] mm, '
                   f'q2 in [{q2_limits[0] * 1e3:g}, {q2_limits[1] * 1e3:g}] mm', fontsize=9)
    axis.legend(loc='lower right')
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    return _save(figure, pyplot, directory, os.path.basename(path))


def _save(figure, pyplot, directory, name):
    path = os.path.join(directory, name)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)
    return path
