"""
A recorded session read back: the joints, the commands, the tip, the goals, the driver.

:func:`load_session` reads an MCAP file that ``record`` wrote (or ``ros2 bag record``, with
the same topics), each message decoded by its type with rclpy's deserializer; a file cut
short (no summary) is read up to its last whole chunk. Times are seconds from the first
message, by the time each message was recorded (its log time).
"""

from dataclasses import dataclass, field
import math

from crossstrip_ros.recording.message_types import message_class

TERMINAL = ('succeeded', 'rejected', 'aborted', 'preempted', 'canceled')


@dataclass
class Goal:
    """One goal's life on goal_status."""

    goal_id: str
    target: tuple = (math.nan, math.nan)      # (x, z) m
    states: list = field(default_factory=list)    # (t, state, {key: value})
    phases: list = field(default_factory=list)    # (t, dither cycle) while executing

    @property
    def terminal(self):
        """Return (t, state, values) of its end, or None while it had none."""
        return next((s for s in self.states if s[1] in TERMINAL), None)

    @property
    def start(self):
        """Return when it was first heard of (s)."""
        return self.states[0][0]


@dataclass
class Session:
    """What a recording holds, by topic kind (times in s from its first message)."""

    path: str
    seconds: float = 0.0
    joints: list = field(default_factory=list)        # (t, q1, q2) measured
    commands: list = field(default_factory=list)      # (t, q1, q2) joint_command, NaN: absent
    trajectories: list = field(default_factory=list)  # (t, [(time from start, q1, q2)])
    tips: list = field(default_factory=list)          # (t, x, z) the model tip (tip_pose)
    measured: list = field(default_factory=list)      # (t, x, z) tip_measured
    goals: dict = field(default_factory=dict)         # goal id -> Goal
    driver: list = field(default_factory=list)        # (t, state, reason)
    counts: dict = field(default_factory=dict)        # topic -> messages
    cut_short: bool = False                           # no summary: read up to the cut


def _joint_values(msg, names=('q1', 'q2')):
    by_name = dict(zip(msg.name, msg.position))
    return tuple(float(by_name.get(name, math.nan)) for name in names)


def _values(status):
    return {pair.key: pair.value for pair in status.values}


def _float(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _messages(path):
    """Yield (topic, type name, log time ns, data); set the flag when the file was cut."""
    from mcap.reader import make_reader, NonSeekingReader

    with open(path, 'rb') as stream:
        try:
            reader = make_reader(stream)
            reader.get_summary()
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                yield channel.topic, schema.name, message.log_time, message.data
            return
        except Exception:                   # noqa: B902 - no summary: read it as a stream
            stream.seek(0)
        yield None, None, None, None        # the mark of a file cut short
        try:
            for schema, channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False):
                yield channel.topic, schema.name, message.log_time, message.data
        except Exception:                   # noqa: B902 - the torn end of a cut file
            return


def load_session(path):
    """Return the Session of an MCAP recording."""
    from rclpy.serialization import deserialize_message

    session, first, classes = Session(path), None, {}
    for topic, type_name, log_time, data in _messages(path):
        if topic is None:
            session.cut_short = True
            continue
        first = log_time if first is None else first
        t = (log_time - first) * 1e-9
        session.seconds = max(session.seconds, t)
        session.counts[topic] = session.counts.get(topic, 0) + 1
        name = topic.rsplit('/', 1)[-1] if '_action' not in topic else topic
        if name not in ('joint_states', 'joint_command', 'joint_trajectory', 'tip_pose',
                        'tip_measured', 'goal_status', 'driver_state'):
            continue
        if type_name not in classes:
            classes[type_name] = message_class(type_name)
        msg = deserialize_message(data, classes[type_name])
        if name == 'joint_states':
            session.joints.append((t, *_joint_values(msg)))
        elif name == 'joint_command':
            session.commands.append((t, *_joint_values(msg)))
        elif name == 'joint_trajectory':
            index = [list(msg.joint_names).index(j) if j in msg.joint_names else None
                     for j in ('q1', 'q2')]
            points = [(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9,
                       *(p.positions[i] if i is not None else math.nan for i in index))
                      for p in msg.points]
            session.trajectories.append((t, points))
        elif name == 'tip_pose':
            session.tips.append((t, msg.pose.position.x, msg.pose.position.z))
        elif name == 'tip_measured':
            session.measured.append((t, msg.point.x, msg.point.z))
        elif name == 'driver_state':          # published on change and every 0.25 s
            state = (msg.message, _values(msg).get('reason', ''))
            if not session.driver or session.driver[-1][1:] != state:
                session.driver.append((t, *state))
        else:
            values = _values(msg)
            goal = session.goals.setdefault(msg.hardware_id, Goal(msg.hardware_id))
            if not goal.states:
                goal.target = (_float(values.get('goal_x')), _float(values.get('goal_z')))
            if not goal.states or goal.states[-1][1:] != (msg.message, values):
                goal.states.append((t, msg.message, values))
            if msg.message == 'executing' and 'dither_cycle' in values:
                goal.phases.append((t, int(_float(values['dither_cycle']))))
    return session


def summary_lines(session):
    """Return the session in a few lines of text."""
    lines = [f'{session.path}: {session.seconds:.1f} s, '
             f'{sum(session.counts.values())} messages on {len(session.counts)} topics'
             + (' (cut short: read up to its last whole chunk)' if session.cut_short else '')]
    ended = [goal for goal in session.goals.values() if goal.terminal is not None]
    by_state = {}
    for goal in ended:
        by_state[goal.terminal[1]] = by_state.get(goal.terminal[1], 0) + 1
    lines.append(f'goals: {len(session.goals)}'
                 + (' (' + ', '.join(f'{n} {state}' for state, n in sorted(by_state.items()))
                    + ')' if by_state else '')
                 + (f', {len(session.goals) - len(ended)} without an end in the recording'
                    if len(ended) < len(session.goals) else ''))
    for goal in sorted(session.goals.values(), key=lambda g: g.start):
        end = goal.terminal
        if end is None:
            lines.append(f'  goal {goal.goal_id} at {goal.start:.1f} s: no end recorded')
            continue
        values = end[2]
        errors = ', '.join(f'{key} {_float(values[key]) * 1e3:.3f} mm'
                           for key in ('tip_error', 'measured_error')
                           if key in values and math.isfinite(_float(values[key])))
        reason = f': {values["reason"]}' if values.get('reason') else ''
        lines.append(f'  goal {goal.goal_id} at {goal.start:.1f} s to ({goal.target[0] * 1e3:.2f},'
                     f' {goal.target[1] * 1e3:.2f}) mm: {end[1]} after '
                     f'{end[0] - goal.start:.2f} s' + (f', {errors}' if errors else '')
                     + reason)
    faults = [(t, reason) for t, state, reason in session.driver if state in ('fault',
                                                                              'halted')]
    lines.append(f'driver: {len(faults)} faults or halts'
                 + ''.join(f'\n  at {t:.1f} s: {reason}' for t, reason in faults))
    return lines
