"""
The tip's path between goals and the dither's sweep, through the testbed (issue 22).

- straight against joint moves on the ideal plant: for three goal pairs, how far the plant's
  true tip (sampled at 500 Hz from the simulated slides) and the model tip of the measured
  joints (joint_states: their two positions may come from feedback frames of different
  times) leave the segment from start to goal, and how long the move takes (by the joint
  states' stamps: from the first motion to the arrival), straight / joint;
- the bounded dither on the physical plant: for dither_max_sweep none, 4, 2 and 1 mm, goals at
  the paper's configurations inside the q1 limits and bent (q1 -2 and 2 mm), each approached
  from the previous goal, from 2 mm below and from 2 mm above in q1: the dither's sweep (the
  model tip of the measured joints during the dither, from the goal's), the repeatability (how
  far apart the plant's true tips of one configuration land over the three approaches) and the
  mean true in-plane error, open loop and closed loop (in closed loop the sweep includes the
  corrections' own travel toward the goal, about the nominal model's error).

Run: python bench/bench_tip_paths.py [--poses 8] [--moves-only | --dither-only]
     [--loop open|closed|both] [--quick]
(after source install/setup.bash: the interfaces)
"""

import argparse
import os
import threading
import time
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.clients.grid import PAPER_Q1, PAPER_Q2  # noqa: E402
from crossstrip_ros.demo.experiment import DEMO_PARAMETERS  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_ros.trajectory.tip_path import deviation, joint_move_time, \
    plan_straight  # noqa: E402
from crossstrip_testing import Rig, values, wait_terminal  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, quiet_logs, report,  # noqa: E402
                                         Table, verdict)
import numpy as np  # noqa: E402

MODEL = CrossStripModel()
# Start and goal joints whose segment stays in the workspace on one branch.
PAIRS = [((0.003, 0.040), (0.001, 0.030)), ((-0.002, 0.045), (-0.0035, 0.028)),
         ((0.0015, 0.025), (0.0035, 0.040))]
BOUNDS = (0.0, 0.004, 0.002, 0.001)


def tip(q):
    return tuple(float(v) for v in MODEL.tip(*q))


def _rig(**parameters):
    rig = Rig(f'paths-{uuid.uuid4().hex[:8]}', 'system', parameters=dict(
        DEMO_PARAMETERS, **parameters), fast_supervision=False)
    rig.ready(30.0)
    return rig


def _set(rig, **parameters):
    from rclpy.parameter import Parameter

    results = rig.testbed.trajectory.set_parameters(
        [Parameter(name, value=value) for name, value in parameters.items()])
    if not all(result.successful for result in results):
        raise RuntimeError(f'parameters {parameters} refused')


def _goal(rig, q, timeout=60.0, lead=False):
    end = wait_terminal(rig, rig.client.send_goal(*tip(q)), timeout)
    # A lead goal only sets the direction of the approach: in closed loop one at a corner of
    # the limits may end at its best pose, short of the tolerance.
    if end.message != 'succeeded' and not (lead and end.message == 'aborted'):
        raise RuntimeError(f'goal {q} {end.message}: {values(end)["reason"]}')
    return end


class TipSampler:
    """The plant's true tip (x, z), sampled on a thread of its own while in the block."""

    def __init__(self, rig, period=0.002):
        self.link, self.period, self.tips = rig.testbed.tracker.link, period, []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            tip = self.link.tip()
            self.tips.append((tip[0], tip[2]))
            time.sleep(self.period)          # pace: the stream's

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _states(rig, mark):
    """Return (stamps s, joints) of the joint states since ``mark``."""
    states = rig.client.joint_states_since(mark)
    stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
    return stamps, np.array([s.position[:2] for s in states])


def move_rows(pairs):
    """Yield (pair, mode, true tip's deviation m, measured joints' deviation m, move time s)."""
    for mode in ('joint', 'straight'):
        rig = _rig(plant='ideal', dither_enabled=False, tip_path=mode)
        try:
            for number, (start, goal) in enumerate(pairs):
                # To the start's joints themselves by a joint move: a straight move ends on
                # the IK branch it follows, maybe the other solution of the same tip (from
                # pair 2's goal, pair 3's start is reached at q1 -1.33 mm, q2 20.5 mm, from
                # where the segment to its goal leaves the limits).
                _set(rig, tip_path='joint')
                _goal(rig, start)
                _set(rig, tip_path=mode)
                mark = rig.client.joint_state_count
                with TipSampler(rig) as true:
                    _goal(rig, goal)
                stamps, joints = _states(rig, mark)
                moving = np.flatnonzero(np.abs(joints - start).max(axis=1) > 1e-5)
                there = np.flatnonzero(np.abs(joints - goal).max(axis=1) <= 1e-5)
                seconds = stamps[there[0]] - stamps[moving[0]] if len(moving) and len(there) \
                    else float('nan')
                off = segment_distance(true.tips, tip(start), tip(goal))
                yield number, mode, off, deviation(MODEL, joints, tip(start), tip(goal)), seconds
        finally:
            rig.close()


def segment_distance(points, start, goal):
    """Return the largest distance (m) of the points (x, z) from the segment start-goal."""
    points, a, b = np.asarray(points, float), np.asarray(start, float), np.asarray(goal, float)
    direction = b - a
    along = np.clip(((points - a) @ direction) / float(direction @ direction), 0.0, 1.0)
    return float(np.max(np.hypot(*(points - a - np.multiply.outer(along, direction)).T)))


def on_the_poses_branch(ended, q, closed_loop):
    """Return True if joints ``ended`` are the pose ``q``'s (not the other IK solution's)."""
    if not closed_loop:
        return bool(np.abs(ended - q).max() <= 1e-4)
    solutions = MODEL.inverse(*tip(q)).solutions or [tuple(q)]
    nearest = min(solutions, key=lambda s: np.hypot(*(ended - s)))
    return bool(np.hypot(*(np.array(nearest) - q)) <= 1e-6)


def dither_rows(poses, bounds, loops):
    """
    Yield a row of the dither table per bound and loop.

    (bound, loop, sweep m, repeatability mean m, worst m, true error mean m, approaches that
    ended on the other IK solution).
    """
    approaches = (None, -0.002, 0.002)
    for loop in loops:
        for bound in bounds:
            rig = _rig(dither_max_sweep=bound, closed_loop=loop, tip_path='joint',
                       tracker_seed=5)
            plant = rig.testbed.tracker.link
            try:
                tips = np.full((len(approaches), len(poses), 2), np.nan)
                sweeps, errors, elsewhere = [], [], 0
                for a, offset in enumerate(approaches):
                    for p, q in enumerate(poses):
                        if offset is not None:
                            lead = (float(np.clip(q[0] + offset, -0.004, 0.004)), q[1])
                            _goal(rig, lead, lead=True)
                        goal_id = rig.client.send_goal(*tip(q))
                        rig.until(lambda: any(values(s).get('phase') == 'dithering' for s in
                                              rig.client.history(goal_id)), 60.0)
                        mark = rig.client.joint_state_count
                        end = wait_terminal(rig, goal_id, 60.0)
                        _, joints = _states(rig, mark)
                        joints = joints.reshape(-1, 2)          # none came: (0, 2)
                        # They may trail the status by a frame: the dither starts at q.
                        at = np.flatnonzero(np.abs(joints - q).max(axis=1) <= 1e-5)
                        joints = joints[at[0]:] if len(at) else joints[:0]
                        if len(joints):
                            model = np.array(MODEL.tip(joints[:, 0], joints[:, 1]))
                            sweeps.append(np.hypot(*(model - tip(q)).T).max())
                        true = plant.tip()
                        ended = np.array(rig.client.joint_states[-1].position[:2])
                        # Only approaches that ended at the pose's joints: from a lead goal the
                        # IK may take the other solution of the same tip, whose true tip is
                        # elsewhere (the plant is not the model) -- a branch, not friction. In
                        # closed loop the corrections move the joints (by a millimetre or
                        # so): there, nearer the pose's joints than the other solution's.
                        if on_the_poses_branch(ended, q, loop):
                            tips[a, p] = true[0], true[2]
                        else:
                            elsewhere += 1
                        if end.message == 'succeeded':
                            errors.append(np.hypot(true[0] - tip(q)[0], true[2] - tip(q)[1]))
                spread = np.nanmax(np.linalg.norm(tips[:, None] - tips[None, :], axis=-1),
                                   axis=(0, 1))
                yield (bound, loop, max(sweeps) if sweeps else float('nan'), np.nanmean(spread),
                       np.nanmax(spread), float(np.mean(errors)) if errors else float('nan'),
                       elsewhere)
            finally:
                rig.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--poses', type=int, default=8,
                        help="the paper's configurations used (those inside the q1 limits), "
                             'spread over the grid (default 8)')
    parser.add_argument('--moves-only', action='store_true',
                        help='the straight and joint moves only (about 4 minutes)')
    parser.add_argument('--dither-only', action='store_true',
                        help='the dither table only')
    parser.add_argument('--loop', choices=('open', 'closed', 'both'), default='both',
                        help="the dither table's rows: open loop, closed loop or both")
    add_quick_option(parser)
    args = parser.parse_args()
    quiet_logs()
    pairs = PAIRS[:1] if args.quick else PAIRS
    moves = Table('goal pair', 'move', 'true tip off the segment (max)',
                  'model tip of joint_states', 'move time (measured)',
                  'straight / joint time: measured', 'planned',
                  'target: straight within 0.5 mm, planned time <= 1.3x')
    rows = [] if args.dither_only else list(move_rows(pairs))
    joint_time = {n: s for n, mode, _, _, s in rows if mode == 'joint'}
    worst_ratio, worst_deviation = 0.0, 0.0
    velocity, acceleration = DEMO_PARAMETERS['profile_velocity'], \
        DEMO_PARAMETERS['profile_acceleration']
    for number, mode, off, measured, seconds in rows:
        ratio = seconds / joint_time[number]
        start, goal = pairs[number]
        planned = plan_straight(MODEL, start, tip(goal), (-0.004, 0.004), (0.020, 0.050),
                                velocity, acceleration).duration / joint_move_time(
                                    start, goal, velocity, acceleration)
        if mode == 'straight':
            worst_ratio, worst_deviation = max(worst_ratio, planned), max(worst_deviation, off)
        shown = verdict(off <= 0.5e-3 and planned <= 1.3) if mode == 'straight' \
            else '(baseline)'
        moves.add(number + 1, mode, f'{off * 1e3:.2f} mm', f'{measured * 1e3:.2f} mm',
                  f'{seconds:.2f} s',
                  f'{ratio:.2f}', f'{planned:.2f}' if mode == 'straight' else '-', shown)
    if rows:
        report(f'straight moves on the ideal plant: the true tip within '
               f'{worst_deviation * 1e3:.2f} mm of the segment, planned {worst_ratio:.2f}x the '
               f'time of the joint move', '0.5 mm, 1.3x',
               worst_deviation <= 0.5e-3 and worst_ratio <= 1.3)
        moves.show()
    if args.moves_only:
        return
    # Inside the q1 limits: at q1 = +/-4 mm an approach from beyond the limit is the goal
    # itself, and the closed loop's correction has no room (it aborts at its best pose).
    # q2 spread over the paper's values, q1 taking -2 and 2 mm in turn (at q1 = 0 the tip
    # does not depend on q2: each approach would end at a q2 of its own).
    count = 1 if args.quick else args.poses
    inside = PAPER_Q1[[1, 3]]
    poses = [(float(inside[i % len(inside)]), float(PAPER_Q2[j])) for i, j in
             enumerate(np.linspace(0, len(PAPER_Q2) - 1, count).round().astype(int))]
    bounds = (0.0, 0.001) if args.quick else BOUNDS
    loops = (False,) if args.quick else \
        {'open': (False,), 'closed': (True,), 'both': (False, True)}[args.loop]
    table = Table('dither_max_sweep', 'loop', 'sweep (max)', 'repeatability: mean', 'worst',
                  'true in-plane error (mean)', 'approaches on the other IK solution',
                  'target: sweep within the bound')
    for bound, loop, sweep, mean, worst, error, elsewhere in dither_rows(poses, bounds, loops):
        # In closed loop the sweep (from the goal's model tip) includes the corrections' own
        # travel, about the model's error: each correction's approach keeps within the bound
        # of its pose (test_closed_loop), the table shows what a user sees.
        shown = '(no target)' if loop else \
            verdict(sweep <= bound * 1.0001) if bound else '(baseline)'
        row = ('none' if not bound else f'{bound * 1e3:.0f} mm', 'closed' if loop else 'open',
               f'{sweep * 1e3:.2f} mm', f'{mean * 1e3:.2f} mm', f'{worst * 1e3:.2f} mm',
               f'{error * 1e3:.2f} mm', f'{elsewhere} of {3 * len(poses)}', shown)
        print('  row:', ' | '.join(str(v) for v in row), flush=True)   # kept if a later one fails
        table.add(*row)
    print()
    table.show()


if __name__ == '__main__':
    main()
