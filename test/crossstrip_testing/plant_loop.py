"""
The goal executor on a physical plant, without ROS: a fast loop for tests and benchmarks.

Set-points move the plant along straight joint paths at once; a 60 Hz tracker with Gaussian
noise streams its tip; time is simulated.
"""

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.plant import PhysicalRobot, PlantParameters
from crossstrip_ros.trajectory import GoalExecutor, Settings, TipGoal
from crossstrip_ros.trajectory.executor import STOP
from crossstrip_ros.trajectory.tip_path import TipPath
import numpy as np

MODEL = CrossStripModel()
FRAME = 1.0 / 60.0


class PlantLoop:
    """The executor, a plant moved along straight joint paths, and a noisy 60 Hz tracker."""

    def __init__(self, settings=Settings(closed_loop=True), plant=PlantParameters(),
                 noise=0.00025, seed=1, model=MODEL):
        self.executor = GoalExecutor(model, settings)
        self.robot = PhysicalRobot(plant, 0.0, 0.035)
        self.rng = np.random.default_rng(seed)
        self.sigma = noise / np.sqrt(3.0)
        self.now = 0.0
        self.statuses = []
        self.executor.on_driver_state(True, '', self.now)
        self.executor.on_joint_state(0.0, 0.035, 0.0, 0.0, self.now)
        self.outlier_at = None
        self.streaming = True

    def _take(self, result):
        statuses, set_point = result
        self.statuses += statuses
        if set_point is STOP:
            return None          # the joints reach every set-point at once: nothing moves
        return set_point

    def _move(self, target):
        """Move the plant to a set-point (or along a straight move's points); return the end."""
        if isinstance(target, TipPath):
            for q1, q2 in target.joints:
                self.robot.update(float(q1), float(q2))
            target = tuple(float(v) for v in target.joints[-1])
        start = (self.robot.q1, self.robot.q2)
        for t in np.linspace(0.0, 1.0, 20)[1:]:
            self.robot.update(start[0] + (target[0] - start[0]) * t,
                              start[1] + (target[1] - start[1]) * t)
        self.now += 0.1
        if self.streaming:           # a tracker streams while the robot moves, too
            self._take(self.executor.on_tip_measured(*self.frame(), self.now, self.now))
        return target

    def frame(self):
        """Return one tracker frame of the tip (x, y, z), with its noise (m)."""
        tip = self.robot.tip() + self.rng.normal(0.0, self.sigma, 3)
        if self.outlier_at is not None and abs(self.now - self.outlier_at) < FRAME:
            tip = tip + (0.01, 0.0, 0.0)
        return tip

    def run(self, x, z, frames=True, limit=2000):
        """Run one goal to its end; return its terminal status."""
        self.streaming = frames
        goal_id = f'{len(self.statuses)}.000000000'
        set_point = self._take(self.executor.submit(TipGoal(goal_id, x, 0.0, z), self.now))
        for _ in range(limit):
            if set_point is not None:
                reached = self._move(set_point)
                set_point = self._take(self.executor.on_joint_state(*reached, 0.0, 0.0,
                                                                    self.now))
                continue
            end = [s for s in self.statuses if s.goal_id == goal_id and s.state.terminal]
            if end:
                return end[0]
            self.now += FRAME
            # The driver keeps streaming joint states while the tip is measured.
            self._take(self.executor.on_joint_state(self.robot.q1, self.robot.q2, 0.0, 0.0,
                                                    self.now))
            if frames:
                set_point = self._take(self.executor.on_tip_measured(*self.frame(), self.now,
                                                                     self.now))
            set_point = set_point or self._take(self.executor.tick(self.now))
        raise AssertionError('the goal did not end')

    def true_error(self, x, z):
        tip = self.robot.tip()
        return float(np.hypot(tip[0] - x, tip[2] - z))


def reachable_goals(count, plant=PlantParameters(), seed=3, models=(MODEL,)):
    """Return goals the plant and every model reach: plant tips at random joints."""
    rng = np.random.default_rng(seed)
    goals = []
    while len(goals) < count:
        tip = PhysicalRobot(plant, rng.uniform(-0.0035, 0.0035), rng.uniform(0.022, 0.048)).tip()
        if all(model.inverse(tip[0], tip[2]).reachable for model in models):
            goals.append((float(tip[0]), float(tip[2])))
    return goals
