"""What the goal executor is configured with: the trajectory node's settable parameters."""

from dataclasses import dataclass

from crossstrip_ros.validation import is_finite_number


@dataclass(frozen=True)
class Settings:
    """What the trajectory node is configured with (SI units)."""

    q1_limits: tuple = (-0.004, 0.004)
    q2_limits: tuple = (0.020, 0.050)
    base_frame: str = 'crossstrip_base'
    out_of_plane_tolerance: float = 0.001
    dither_enabled: bool = True
    dither_amplitude: float = 0.001
    dither_cycles: int = 5
    position_tolerance: float = 2e-6
    velocity_tolerance: float = 1e-4
    settle_time: float = 0.0
    goal_timeout: float = 60.0
    joint_states_timeout: float = 0.5
    joint_states_pause: float = 1.0
    ready_wait: float = 1.0
    unreachable_policy: str = 'reject'
    closed_loop: bool = False
    closed_loop_tolerance: float = 0.0002
    closed_loop_iterations: int = 8
    closed_loop_samples: int = 15
    closed_loop_timeout: float = 1.0
    closed_loop_outlier: float = 0.002
    tip_path: str = 'straight'
    tip_path_fallback: str = 'joint'
    profile_velocity: tuple = (0.01, 0.01)
    profile_acceleration: tuple = (0.1, 0.1)
    dither_max_sweep: float = 0.0
    servo_timeout: float = 0.1
    servo_max_speed: float = 0.01

    def __post_init__(self):
        for name, choices in (('unreachable_policy', ('reject', 'nearest')),
                              ('tip_path', ('straight', 'joint')),
                              ('tip_path_fallback', ('joint', 'reject'))):
            if getattr(self, name) not in choices:
                raise ValueError(f'{name} must be ' + ' or '.join(repr(c) for c in choices) +
                                 f', got {getattr(self, name)!r}')
        for name in ('profile_velocity', 'profile_acceleration'):
            values = getattr(self, name)
            if len(values) != 2 or not all(is_finite_number(v) and v > 0.0 for v in values):
                raise ValueError(f'{name} must be two positive numbers (q1, q2), got '
                                 f'{list(values)}')
