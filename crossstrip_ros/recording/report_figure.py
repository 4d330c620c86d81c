"""A recorded session as one PNG (matplotlib, optional: imported only here)."""

import math

from crossstrip_ros.measured.figures import pyplot_module

STATE_COLOURS = {'succeeded': 'tab:green', 'aborted': 'tab:red', 'rejected': 'tab:red',
                 'preempted': 'tab:orange', 'canceled': 'tab:orange'}


def _shade(axes, session):
    """Shade each goal's dither (light) and its end; mark the driver's faults and halts."""
    for goal in session.goals.values():
        end = goal.terminal
        if goal.phases:
            dither = [t for t, cycle in goal.phases if cycle > 0]
            if dither:
                axes.axvspan(dither[0], end[0] if end else session.seconds, color='tab:blue',
                             alpha=0.08, lw=0)
        if end is not None:
            axes.axvline(end[0], color=STATE_COLOURS.get(end[1], 'grey'), lw=0.8, alpha=0.7)
    for t, state, _ in session.driver:
        if state in ('fault', 'halted'):
            axes.axvline(t, color='tab:red', lw=1.5, ls='--')


def plot_session(session, path):
    """Write the session's PNG to ``path``: joints, the tip's path, each goal's outcome."""
    pyplot = pyplot_module()
    figure, ((joints, plane), (outcome, tip_error)) = pyplot.subplots(
        2, 2, figsize=(13, 8.5), gridspec_kw={'height_ratios': (1.2, 1)})
    figure.suptitle(f'{session.path}: {session.seconds:.1f} s, {len(session.goals)} goals')
    # Joints against time, measured (lines) and commanded (joint_command dots, the
    # trajectories' points at their times).
    for index, (name, colour) in enumerate((('q1', 'tab:blue'), ('q2', 'tab:purple'))):
        if session.joints:
            joints.plot([s[0] for s in session.joints],
                        [s[1 + index] * 1e3 for s in session.joints],
                        color=colour, lw=1.0, label=f'{name} measured')
        commanded = [(c[0], c[1 + index]) for c in session.commands
                     if not math.isnan(c[1 + index])]
        planned = [(t + offset, point[index]) for t, points in session.trajectories
                   for offset, *point in points if not math.isnan(point[index])]
        if commanded or planned:
            joints.plot([t for t, _ in commanded + planned],
                        [q * 1e3 for _, q in commanded + planned], '.', ms=2.5,
                        color=colour, alpha=0.5, label=f'{name} commanded')
    _shade(joints, session)
    joints.set_xlabel('time (s)')
    joints.set_ylabel('joint (mm)')
    joints.set_title('joints (shaded: dithering; lines: goal ends, dashed: faults)')
    joints.legend(fontsize=8, loc='best')
    # The tip in the bending plane: the model tip, the tracker's, each goal and its end.
    if session.tips:
        plane.plot([x * 1e3 for _, x, _ in session.tips], [z * 1e3 for _, _, z in session.tips],
                   color='grey', lw=1.0, label='tip (model, tip_pose)')
    if session.measured:
        plane.plot([x * 1e3 for _, x, _ in session.measured],
                   [z * 1e3 for _, _, z in session.measured], '.', ms=1.5, color='tab:cyan',
                   alpha=0.4, label='tip (tracker)')
    for goal in session.goals.values():
        end = goal.terminal
        colour = STATE_COLOURS.get(end[1], 'grey') if end else 'grey'
        plane.plot(goal.target[0] * 1e3, goal.target[1] * 1e3, 'x', color=colour, ms=8)
    plane.set_aspect('equal', adjustable='datalim')
    plane.set_xlabel('x (mm)')
    plane.set_ylabel('z (mm)')
    plane.set_title('the tip in the bending plane (x: goals, by outcome)')
    if session.tips or session.measured:
        plane.legend(fontsize=8, loc='best')
    # Each goal's outcome and error.
    goals = sorted(session.goals.values(), key=lambda g: g.start)
    labels, heights, colours, errors = [], [], [], []
    for number, goal in enumerate(goals, start=1):
        end = goal.terminal
        labels.append(str(number))
        heights.append(end[0] - goal.start if end else session.seconds - goal.start)
        colours.append(STATE_COLOURS.get(end[1], 'grey') if end else 'lightgrey')
        values = end[2] if end else {}
        error = values.get('measured_error', values.get('tip_error', 'nan'))
        try:
            errors.append(float(error) * 1e3)
        except ValueError:
            errors.append(math.nan)
    outcome.bar(labels, heights, color=colours)
    outcome.set_xlabel('goal')
    outcome.set_ylabel('time to its end (s)')
    outcome.set_title('each goal: its time (green succeeded, red aborted or rejected, '
                      'orange preempted or canceled)', fontsize=9)
    tip_error.bar(labels, errors, color=colours)
    tip_error.set_xlabel('goal')
    tip_error.set_ylabel('error at its end (mm)')
    tip_error.set_title('measured error (the tracker), else the model tip error', fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    pyplot.close(figure)
    return path
