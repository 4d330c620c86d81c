"""
Validation of incoming motion commands (no ROS): joint commands and timed trajectories.

Everything is checked before anything moves: a bad message is rejected whole, with a reason.
"""

import math

from crossstrip_ros.validation import is_finite_number


def parse_joint_command(names, positions, joints):
    """
    Return {joint: position} from a JointState-like command; raise ValueError with the reason.

    ``joints`` are the joints this driver has; a command may name any subset of them, once each.
    """
    names, positions = list(names), list(positions)
    if not names:
        raise ValueError('no joint names')
    if len(positions) != len(names):
        raise ValueError(f'{len(names)} names but {len(positions)} positions')
    if len(set(names)) != len(names):
        raise ValueError(f'joint names repeat: {names}')
    unknown = [name for name in names if name not in joints]
    if unknown:
        raise ValueError(f'unknown joint(s) {unknown} (joints: {list(joints)})')
    bad = [name for name, value in zip(names, positions) if not is_finite_number(value)]
    if bad:
        raise ValueError(f'non-finite position for {bad}')
    return dict(zip(names, (float(value) for value in positions)))


def limit_violation(positions, limits):
    """
    Return why set-points are unacceptable, or '' if they are fine.

    ``positions`` maps joint -> m; ``limits`` maps each joint this driver has to (low, high).
    Nothing is clamped: a value outside its limits is refused whole.
    """
    for joint, value in positions.items():
        if joint not in limits:
            return f'unknown joint {joint!r} (joints: {", ".join(limits)})'
        if not is_finite_number(value):
            return f'{joint}: position {value!r} is not a finite number'
        low, high = limits[joint]
        if not low <= value <= high:
            return f'{joint}: position {value!r} m is outside its limits [{low}, {high}] m'
    return ''


def parse_trajectory(joint_names, points, joints):
    """
    Return [(seconds from start, {joint: position})] for a trajectory; raise ValueError.

    ``points`` is a sequence of (positions, seconds from start). Times must be finite,
    non-negative and strictly increasing; every point must give every named joint.
    """
    if not points:
        raise ValueError('no points')
    plan = []
    previous = -math.inf
    for number, (positions, seconds) in enumerate(points):
        try:
            target = parse_joint_command(joint_names, positions, joints)
        except ValueError as error:
            raise ValueError(f'point {number}: {error}') from None
        if not is_finite_number(seconds) or seconds < 0.0:
            raise ValueError(f'point {number}: time_from_start {seconds!r} s is not a finite '
                             f'non-negative time')
        if seconds <= previous:
            raise ValueError(f'point {number}: time_from_start {seconds} s does not increase '
                             f'(previous {previous} s)')
        previous = seconds
        plan.append((float(seconds), target))
    return plan


class TrajectoryPlayer:
    """Hands out the set-points of a parsed trajectory as their times come."""

    def __init__(self, plan, start):
        self._plan = list(plan)
        self._start = start
        self._next = 0

    @property
    def done(self):
        """Return True once every point was handed out."""
        return self._next >= len(self._plan)

    def due(self, now):
        """Return the latest point whose time has come and not been handed out, or None."""
        latest = None
        while self._next < len(self._plan) and self._start + self._plan[self._next][0] <= now:
            latest = self._plan[self._next][1]
            self._next += 1
        return latest
