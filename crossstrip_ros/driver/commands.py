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


def ended_in_the_past(plan, stamp, now):
    """
    Return why a trajectory stamped ``stamp`` (s, 0: none) ends before ``now`` (s), or ''.

    As joint_trajectory_controller judges it: one stamped 0 starts on receipt; one whose last
    point was due before now is refused whole (nothing moves).
    """
    if stamp <= 0.0:
        return ''
    ends = stamp + plan[-1][0]
    if ends >= now:
        return ''
    return (f'it ended {now - ends:.3f} s ago (stamp {stamp:.3f} s, last point at '
            f'{plan[-1][0]:g} s; now {now:.3f} s): nothing moves')


def segment_speed_violation(plan, start, velocities):
    """
    Return why a trajectory is faster than the profile allows, or ''.

    ``plan`` as from :func:`parse_trajectory`, ``start`` the joints (dict joint -> m) where it
    begins, ``velocities`` each joint's profile velocity (m/s). A first point at time 0 is a
    plain set-point (reached as fast as the profile goes) and not checked.
    """
    previous_time, previous = 0.0, start
    for number, (seconds, target) in enumerate(plan):
        duration = seconds - previous_time
        if duration > 0.0:
            for joint, value in target.items():
                speed = abs(value - previous[joint]) / duration
                if speed > velocities[joint]:
                    return (f'point {number}: {joint} would have to move at {speed:.6g} m/s, '
                            f'faster than its profile_velocity {velocities[joint]} m/s')
        previous_time, previous = seconds, dict(previous, **target)
    return ''


class TrajectoryPlayer:
    """
    The set-points of a parsed trajectory, so that each point is reached at its time.

    As joint_trajectory_controller means a trajectory: the joints go from where they are at
    the start (``start``, dict joint -> m) to each point by its ``time_from_start``, linearly
    in between. :meth:`due` gives, every control cycle, the position ``lead`` seconds ahead
    (the delay from a set-point to the drive moving on it), plus, per joint, the distance a
    profile-position drive trails a set-point moving at u: u |u| / (2 deceleration) (it
    approaches every set-point on its braking curve), never past the segment's end.

    The trajectory's time advances by at most ``max_step`` per call, the first call's from 0:
    a control cycle that comes late (a loaded machine stalls it for tens of milliseconds), or
    a trajectory stamped a while ago, slows the trajectory down instead of making the
    set-points jump: the rest plays at its own speed, late by the time lost. Each drive would
    take a jump at its own profile speed, and the joints would leave the path between them;
    this way the slides keep to the path and arrive late.
    """

    def __init__(self, plan, start_time, start, lead=0.0, decelerations=None, max_step=None):
        self._times = [0.0] + [seconds for seconds, _ in plan]
        self._points = [dict(start)]
        for _, target in plan:
            self._points.append(dict(self._points[-1], **target))
        joints = set().union(*(target for _, target in plan))
        self._points = [{joint: point[joint] for joint in joints} for point in self._points]
        self._start = start_time
        self._lead = lead
        self._trail = {joint: 0.5 / decelerations[joint] for joint in joints} \
            if decelerations else dict.fromkeys(joints, 0.0)
        self._max_step = max_step
        self._played = None           # (the trajectory's time, the call's time) of the last call
        self.done = False

    def due(self, now):
        """Return the set-points (dict joint -> m) for ``now``; None once the last was given."""
        if self.done:
            return None
        t = now - self._start
        if self._played is None and t + self._lead < 0.0:
            return dict(self._points[0])    # its time has not come: it waits where it starts
        if self._max_step is not None:
            if self._played is None:
                # The first sample too: one stamped in the past starts from its beginning,
                # not from where its stamp says it should be by now (a jump).
                t = min(t, self._max_step)
            else:
                played, then = self._played
                t = min(t, played + min(max(now - then, 0.0), self._max_step))
        self._played = (t, now)
        t += self._lead
        times, points = self._times, self._points
        if t >= times[-1]:
            self.done = True
            return dict(points[-1])
        if t < 0.0:
            return dict(points[0])
        k = next(k for k in range(1, len(times)) if t < times[k])
        duration = times[k] - times[k - 1]
        fraction = (t - times[k - 1]) / duration
        set_points = {}
        for joint, end in points[k].items():
            begin = points[k - 1][joint]
            speed = (end - begin) / duration
            ahead = begin + fraction * (end - begin) + speed * abs(speed) * self._trail[joint]
            # Never past the segment's end: the set-points stay between the points (and so
            # within the joint limits that every point was checked against).
            set_points[joint] = min(max(ahead, min(begin, end)), max(begin, end))
        return set_points
