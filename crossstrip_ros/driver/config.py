"""Configuration of the master and of each axis, validated at construction."""

from dataclasses import dataclass, field

from crossstrip_ros.cia402.scaling import JointScaling
from crossstrip_ros.validation import limits, positive, require


# Sane upper bounds of a profile on any slide of this kind (a lead-screw stage of a few
# centimetres): far above the prototype's figures, far below a typo's. Where the drive's
# dictionary has its maxima (0x607F, 0x60C5, 0x60C6), those bound the profile too (see
# profile_excess), read from the drive at configuration.
SANE_VELOCITY = 1.0           # m/s
SANE_ACCELERATION = 100.0     # m/s^2

# (the drive's maximum, AxisConfig field, parameter, object)
MAXIMA = (('velocity', 'profile_velocity', '0x607F max profile velocity'),
          ('acceleration', 'profile_acceleration', '0x60C5 max acceleration'),
          ('deceleration', 'profile_deceleration', '0x60C6 max deceleration'))


def profile_excess(config, maxima):
    """
    Return why ``config``'s profile exceeds the drive's maxima ('' if it does not).

    ``maxima`` maps AxisConfig fields (velocity, acceleration, deceleration) to the drive's
    maxima in SI units; a field the drive has no maximum for is not judged.
    """
    for field_name, parameter, obj in MAXIMA:
        if field_name in maxima and getattr(config, field_name) > maxima[field_name]:
            return (f'{config.joint}: {parameter} {getattr(config, field_name):g} exceeds the '
                    f"drive's {obj} ({maxima[field_name]:g} in SI units)")
    return ''


@dataclass(frozen=True)
class AxisConfig:
    """One slide: its drive, its units and its motion limits (SI units)."""

    joint: str
    node_id: int
    eds: str
    counts_per_meter: float = 1e6
    offset: float = 0.0
    limits: tuple = (-0.004, 0.004)
    velocity: float = 0.01            # m/s
    acceleration: float = 0.1         # m/s^2
    deceleration: float = 0.1         # m/s^2
    quick_stop_deceleration: float = 0.5   # m/s^2 (0x6085)
    homing_method: int = 35           # 0: no homing (absolute encoder)
    homing_speed: float = 0.002       # m/s, search for the switch
    homing_zero_speed: float = 0.0005  # m/s, search for zero
    homing_acceleration: float = 0.05  # m/s^2

    def __post_init__(self):
        require(isinstance(self.node_id, int) and 1 <= self.node_id <= 127,
                f'{self.joint}: node id must be 1 ... 127, got {self.node_id!r}')
        limits(f'{self.joint} limits', self.limits, strict=True)
        for name in ('velocity', 'acceleration', 'deceleration', 'quick_stop_deceleration',
                     'homing_speed',
                     'homing_zero_speed', 'homing_acceleration'):
            positive(f'{self.joint}: {name}', getattr(self, name))
        require(self.velocity <= SANE_VELOCITY,
                f'{self.joint}: velocity must be at most {SANE_VELOCITY} m/s, got '
                f'{self.velocity!r}')
        for name in ('acceleration', 'deceleration', 'quick_stop_deceleration'):
            require(getattr(self, name) <= SANE_ACCELERATION,
                    f'{self.joint}: {name} must be at most {SANE_ACCELERATION} m/s^2, got '
                    f'{getattr(self, name)!r}')
        require(-128 <= self.homing_method <= 127,
                f'{self.joint}: homing_method must fit an INTEGER8, got {self.homing_method!r}')
        self.scaling  # validates counts_per_meter and offset

    @property
    def scaling(self):
        """Return the joint <-> counts conversion."""
        return JointScaling(self.counts_per_meter, self.offset)


@dataclass(frozen=True)
class MasterConfig:
    """The bus and the supervision of both axes."""

    axes: tuple = field(default_factory=tuple)
    can_interface: str = 'virtual'
    can_channel: str = 'crossstrip'
    can_bitrate: int = 1000000
    master_node_id: int = 127
    heartbeat_period: float = 0.05        # s, ours and the drives'
    heartbeat_timeout: float = 0.2        # s without a drive heartbeat = lost
    consumer_timeout: float = 0.2         # s the drives allow without our heartbeat
    feedback_period: float = 0.005        # s, TPDO event timer
    feedback_sync: bool = False           # TPDOs on SYNC (sent every feedback_period) instead
    stale_timeout: float = 0.1            # s without a TPDO while operational = stale feedback
    boot_timeout: float = 2.0             # s to wait for a boot-up message
    boot_retries: int = 2
    sdo_timeout: float = 0.3              # s per SDO answer
    homing_timeout: float = 30.0          # s
    cycle_stall_timeout: float = 0.1      # s without a step() before our heartbeat is withheld
    can_log: str = ''                     # every frame sent and received into this file

    def __post_init__(self):
        require(len(self.axes) >= 1, 'at least one axis is needed')
        ids = [axis.node_id for axis in self.axes]
        require(len(set(ids)) == len(ids), f'node ids must differ, got {ids}')
        require(self.master_node_id not in ids and 1 <= self.master_node_id <= 127,
                f'master_node_id must be 1 ... 127 and differ from the drives, '
                f'got {self.master_node_id}')
        for name in ('heartbeat_period', 'heartbeat_timeout', 'consumer_timeout',
                     'feedback_period', 'stale_timeout', 'boot_timeout', 'sdo_timeout',
                     'homing_timeout', 'cycle_stall_timeout'):
            positive(name, getattr(self, name))
        require(self.heartbeat_timeout > self.heartbeat_period,
                'heartbeat_timeout must exceed heartbeat_period')
        require(self.consumer_timeout > self.heartbeat_period,
                'consumer_timeout must exceed heartbeat_period')
        require(self.stale_timeout > self.feedback_period,
                'stale_timeout must exceed feedback_period')
