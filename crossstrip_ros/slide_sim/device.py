"""
The simulated drive's CiA 402 device: power states, profile position, homing and faults.

The power state machine is the table of :mod:`crossstrip_ros.cia402.statemachine`; this module
adds what the states do to a slide: profile position moves with the set-point handshake and the
software limits, the halt bit's braking on the profile deceleration, homing on the current
position (35) or on a simulated negative limit switch (17), following-error supervision, and
the drive's own reactions by their option codes, as a vendor's drive has them: quick stop
(0x605A: its ramp, then switch on disabled or a hold), the fault reaction (0x605E: 0 cuts the
power stage, 1-4 brake first), the loss of the master's heartbeat (0x6007: 0 runs on, 1 faults,
2 disables voltage, 3 quick-stops), shutdown and disable operation under a moving slide (0x605B,
0x605C: 0 at once, 1 after braking on the profile deceleration).

Like a real drive, the slide keeps its momentum: a power stage switched off while the slide
moves (disable voltage, shutdown, disable operation, or quick stop option code 0) lets it
coast to rest on its friction alone. Every such cut is counted in :attr:`power_cuts` and
logged with its speed, so a test can assert that the master never made one.
"""

import enum
import logging
import math

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.statemachine import POWERED, State
from crossstrip_ros.slide_sim.motion import ProfileMotion

EMCY_FOLLOWING_ERROR = 0x8611
SUPPORTED_MODES = (0, od.PROFILE_POSITION_MODE, od.HOMING_MODE)
SUPPORTED_HOMING = (od.HOMING_ON_CURRENT_POSITION, od.HOMING_ON_CURRENT_POSITION_2017,
                    od.HOMING_ON_NEGATIVE_LIMIT_SWITCH)
ERROR_CODE = 0x603F
COAST_DECELERATION = 20000.0     # counts/s^2: the slide's friction with the power stage off

_LOG = logging.getLogger(__name__)


class Homing(enum.Enum):
    """The device's homing procedure."""

    SEARCH = 'searching the limit switch'
    DONE = 'homing attained'


def error_register(code):
    """Return the error register (0x1001) bits CiA 301 sets for an EMCY error code."""
    register = 0x01 | {0x2: 0x02, 0x3: 0x04, 0x4: 0x08}.get(code >> 12, 0)
    if code >> 8 in (0x81, 0x82):
        register |= 0x10
    elif code >> 12 == 0x8:
        register |= 0x20
    return register


class Cia402Device:
    """
    One slide and its servo drive, in position counts.

    Parameters
    ----------
    store : ObjectStore
    faults : Faults
        The drive's fault switches (``stalled``, ``jammed`` act on the slide).
    emergency : callable
        ``emergency(code, register)`` sends an EMCY.
    position : float
        Slide position at power-on (counts); the encoder reads it as it is until homed.
    negative_limit_switch : float
        Where homing method 17 finds its switch (counts, slide frame).
    absolute_encoder : bool
        Whether the encoder keeps its reading through a power cycle.
    coast_deceleration : float
        Deceleration of a slide whose power stage is off (counts/s^2, its friction);
        ``math.inf`` stops it at once (ideal motion, for tests that need exact timing).
    name : str
        How log lines name the drive.

    """

    def __init__(self, store, faults, emergency, position=0.0, negative_limit_switch=-50000,
                 absolute_encoder=False, coast_deceleration=COAST_DECELERATION, name='drive'):
        if not coast_deceleration > 0.0:
            raise ValueError(f'coast_deceleration must be > 0 counts/s^2, got '
                             f'{coast_deceleration!r}')
        self.store = store
        self.name = name
        self.coast_deceleration = coast_deceleration
        self.power_cuts = []                     # (speed counts/s, from state, to state)
        self._quick_stop_code = None             # 0x605A as the running quick stop took it
        self._fault_ramp = None                  # 0x605E as the running fault reaction took it
        self._braking_to = None                  # shutdown/disable operation after braking
        self.absolute_encoder = absolute_encoder
        self.faults = faults
        self._emergency = emergency
        self.negative_limit_switch = negative_limit_switch
        self.slide = ProfileMotion(position)     # physical slide position, counts
        self.encoder_zero = 0.0                  # actual position = slide - encoder zero
        self.state = State.NOT_READY_TO_SWITCH_ON
        self._controlword = 0
        self._demand = float(position)           # position demand (counts, slide frame)
        self._demand_velocity = 0.0
        self._target = None                      # active profile target (slide frame)
        self._homing = None
        self._homing_error = False
        self._set_point_acknowledged = False
        self._internal_limit = False
        self._following_error = False
        self.fault_cause = None         # an EMCY code a fault reset does not clear (hardware)

    @property
    def position_actual(self):
        """Return what the encoder reports (0x6064, counts)."""
        return int(round(self.slide.position - self.encoder_zero))

    # -- power ----------------------------------------------------------------------------

    def power_off(self):
        """
        Lose power: the slide stops where it is; not ready to switch on until booted.

        An incremental encoder then counts from zero where the slide stands (the reference is
        lost: the drive must be homed again); an absolute one keeps its reading.
        """
        self._enter(State.NOT_READY_TO_SWITCH_ON)     # a cut, if the slide was moving
        # A drive without power runs no model: its slide is taken to stop where it is.
        self.slide.stop()
        self._target = self._homing = None
        if not self.absolute_encoder:
            self.encoder_zero = self.slide.position

    def booted(self):
        """Finish initialisation (switch on disabled) after the boot-up message."""
        if self.state is State.NOT_READY_TO_SWITCH_ON:
            self.state = State.SWITCH_ON_DISABLED
        self.update_statusword()

    def fault(self, code, persistent=False):
        """
        Enter fault reaction with an EMCY (ignored while already faulted).

        A ``persistent`` fault (a broken encoder, a hot power stage) outlives fault resets:
        the drive stays in fault, saying nothing more (the EMCY went out once), until
        :meth:`clear_fault_cause`.
        """
        if persistent:
            self.fault_cause = code
        if self.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return
        register = error_register(code)
        self.store.put(od.ERROR_REGISTER, 0, register)
        self.store.put(ERROR_CODE, 0, code)
        # 0x605E: 0 switches the power stage off at once (the slide coasts); 1 brakes on the
        # profile deceleration; 2 (CiA 402's default), 3 and 4 on the quick stop ramp.
        self._fault_ramp = self.store.get(od.FAULT_REACTION_OPTION_CODE, 0, 2)
        self._braking_to = None
        self._enter(State.FAULT if self._fault_ramp == 0 else State.FAULT_REACTION_ACTIVE)
        self._target = self._homing = None
        self.update_statusword()
        self._emergency(code, register)

    def connection_lost(self, code):
        """
        React to the loss of the master's heartbeat by 0x6007 (abort connection option code).

        0: no action (the slide runs on to its target), 1: fault, 2: disable voltage (the
        power stage goes off: a moving slide coasts), 3: quick stop. The EMCY goes out in each
        case, as CiA 301's heartbeat consumer sends it.
        """
        option = self.store.get(od.ABORT_CONNECTION_OPTION_CODE, 0, 1)
        if option == 1:
            self.fault(code)
            return
        self._emergency(code, error_register(code))
        if option == 2:
            self._braking_to = None
            self._enter(State.SWITCH_ON_DISABLED)
        elif option == 3 and self.state is State.OPERATION_ENABLED:
            self._on_controlword(sm.QUICK_STOP)
            return
        if self.state is not State.OPERATION_ENABLED:
            self._target = self._homing = None
        self.update_statusword()

    def clear_fault_cause(self):
        """Remove the persistent fault's cause: the next fault reset clears the fault."""
        self.fault_cause = None

    # -- objects --------------------------------------------------------------------------

    def check(self, index, subindex, value):
        """Return 0x06090030 (value range) for modes and homing methods not simulated."""
        if index == od.MODES_OF_OPERATION and value not in SUPPORTED_MODES:
            return 0x06090030
        if index == od.HOMING_METHOD and value not in SUPPORTED_HOMING:
            return 0x06090030
        return 0

    def write(self, index, subindex, value):
        """Apply a written value (SDO or RPDO) that the device acts on."""
        self.store.put(index, subindex, value)
        if index == od.CONTROLWORD:
            self._on_controlword(value)
        elif index == od.MODES_OF_OPERATION:
            self.store.put(od.MODES_OF_OPERATION_DISPLAY, 0, value)
            self._target = self._homing = None
            self._homing_error = False

    def _on_controlword(self, controlword):
        previous, self._controlword = self._controlword, controlword
        state = self.state
        if controlword & sm.CW_FAULT_RESET and not previous & sm.CW_FAULT_RESET:
            if state is State.FAULT and self.fault_cause is not None:
                pass        # the cause is still there: the reset does nothing
            elif state is State.FAULT:
                self.state = State.SWITCH_ON_DISABLED
                self.store.put(od.ERROR_REGISTER, 0, 0)
                self.store.put(ERROR_CODE, 0, 0)
                self._following_error = False
                self._emergency(0x0000, 0)
            self.update_statusword()
            return
        new = sm.device_transition(state, controlword)
        if state is State.QUICK_STOP_ACTIVE and new is State.OPERATION_ENABLED and \
                self._quick_stop_code not in od.QUICK_STOP_HOLDING_CODES:
            new = state          # transition 16 exists only where the quick stop holds (5-8)
        if state is State.OPERATION_ENABLED:
            new = self._braking_first(new)
        if new is State.QUICK_STOP_ACTIVE and state is not State.QUICK_STOP_ACTIVE:
            self._quick_stop_code = self.store.get(od.QUICK_STOP_OPTION_CODE, 0, 2)
            if self._quick_stop_code == 0:
                new = State.SWITCH_ON_DISABLED      # option code 0: disable the drive at once
        self._enter(new)
        if self.state is State.OPERATION_ENABLED and state is not State.OPERATION_ENABLED \
                and state is not State.QUICK_STOP_ACTIVE:
            self._demand = self.slide.position
        if self.state is not State.OPERATION_ENABLED:
            self._target = self._homing = None      # a ramp, or nothing, takes over
        if self.state is State.OPERATION_ENABLED:
            self._operation_mode_bits(previous, controlword)
        self.update_statusword()

    def _braking_first(self, new):
        """
        Shutdown (8) and disable operation (5) under a moving slide, by 0x605B and 0x605C.

        Option code 1 brakes on the profile deceleration first, in operation enabled, and
        takes the transition at standstill; 0 takes it at once (the slide coasts). Return the
        state to enter now.
        """
        option = {State.READY_TO_SWITCH_ON: od.SHUTDOWN_OPTION_CODE,
                  State.SWITCHED_ON: od.DISABLE_OPERATION_OPTION_CODE}.get(new)
        if option is None:
            self._braking_to = None
            return new
        if self.slide.velocity != 0.0 and self.store.get(option, 0, 0) == 1:
            self._braking_to = new
            self._target = self._homing = None
            return State.OPERATION_ENABLED
        self._braking_to = None
        return new

    def _operation_mode_bits(self, previous, controlword):
        rising = controlword & sm.CW_NEW_SET_POINT and not previous & sm.CW_NEW_SET_POINT
        mode = self.store.get(od.MODES_OF_OPERATION_DISPLAY)
        if mode == od.PROFILE_POSITION_MODE:
            if rising:
                target = self.store.get(od.TARGET_POSITION)
                low = self.store.get(od.SOFTWARE_POSITION_LIMIT, 1)
                high = self.store.get(od.SOFTWARE_POSITION_LIMIT, 2)
                self._internal_limit = not low <= target <= high
                self._target = min(max(target, low), high) + self.encoder_zero
                self._set_point_acknowledged = True
            elif not controlword & sm.CW_NEW_SET_POINT:
                self._set_point_acknowledged = False
        elif mode == od.HOMING_MODE:
            if rising:
                self._homing_error = False
                if self.store.get(od.HOMING_METHOD) in (od.HOMING_ON_CURRENT_POSITION,
                                                        od.HOMING_ON_CURRENT_POSITION_2017):
                    self._home_here()
                else:
                    self._homing = Homing.SEARCH
            elif not controlword & sm.CW_HOMING_START and self._homing is Homing.SEARCH:
                self._homing = None                   # homing interrupted

    def _enter(self, state):
        """Take ``state``; a power stage switched off under a moving slide is a cut."""
        previous, self.state = self.state, state
        if previous in POWERED and state not in POWERED and self.slide.velocity != 0.0:
            speed = abs(self.slide.velocity)
            self.power_cuts.append((speed, previous, state))
            _LOG.warning('%s: power stage cut while moving at %.0f counts/s (%s -> %s): the '
                         'slide coasts', self.name, speed, previous.value, state.value)

    def _home_here(self):
        self.encoder_zero = self.slide.position - self.store.get(od.HOME_OFFSET)
        self._demand = self.slide.position
        self._homing = Homing.DONE

    # -- motion ---------------------------------------------------------------------------

    @property
    def in_motion(self):
        """Return True while the slide, its demand or a homing search can move."""
        return (self.slide.velocity != 0.0 or self._homing is Homing.SEARCH
                or self.faults.stalled and self._target is not None
                or self._target is not None and self.slide.position != self._target
                and not self._controlword & sm.CW_HALT)

    def move(self, dt):
        """Advance the slide by dt seconds."""
        state, get = self.state, self.store.get
        profile_deceleration = get(od.PROFILE_DECELERATION, 0, get(od.PROFILE_ACCELERATION))
        quick_stop_deceleration = get(od.QUICK_STOP_DECELERATION, 0, profile_deceleration)
        if state is State.QUICK_STOP_ACTIVE:
            code = self._quick_stop_code
            ramp = profile_deceleration if code in od.QUICK_STOP_ON_PROFILE_RAMP \
                else quick_stop_deceleration
            if self.slide.brake(dt, ramp) and code not in od.QUICK_STOP_HOLDING_CODES:
                self._enter(State.SWITCH_ON_DISABLED)       # at standstill: no cut
            self._demand = self.slide.position
        elif state is State.FAULT_REACTION_ACTIVE:
            # The fault reaction by 0x605E: brake on its ramp, then fault.
            ramp = profile_deceleration if self._fault_ramp == 1 else quick_stop_deceleration
            if self.slide.brake(dt, ramp):
                self._enter(State.FAULT)
            self._demand = self.slide.position
        elif self._braking_to is not None:
            # A shutdown or disable operation with option code 1: brake, then take it.
            if self.slide.brake(dt, profile_deceleration):
                self._enter(self._braking_to)
                self._braking_to = None
            self._demand = self.slide.position
        elif state not in POWERED:
            if self.slide.velocity != 0.0:                  # no torque: the slide coasts
                if math.isinf(self.coast_deceleration):
                    self.slide.stop()
                else:
                    self.slide.brake(dt, self.coast_deceleration)
            self._demand = self.slide.position
        elif not self._controlword & sm.CW_HALT:
            self._follow_profile(dt)
        else:
            self.slide.brake(dt, profile_deceleration)      # halt: the profile's ramp
            self._demand = self.slide.position

    def _follow_profile(self, dt):
        get = self.store.get
        mode = get(od.MODES_OF_OPERATION_DISPLAY)
        if mode == od.HOMING_MODE and self._homing is Homing.SEARCH:
            self.slide.step(dt, self.negative_limit_switch, get(od.HOMING_SPEEDS, 1),
                            get(od.HOMING_ACCELERATION), get(od.HOMING_ACCELERATION))
            self._demand = self.slide.position
            if self.slide.position <= self.negative_limit_switch:
                self._home_here()
            return
        if mode != od.PROFILE_POSITION_MODE or self._target is None:
            return
        # A drive without a profile deceleration (0x6084) brakes with its acceleration; the
        # maxima (0x607F, 0x60C5, 0x60C6) bound the profile where the dictionary has them.
        profile = (min(get(od.PROFILE_VELOCITY), get(od.MAX_PROFILE_VELOCITY, 0, math.inf)),
                   min(get(od.PROFILE_ACCELERATION), get(od.MAX_ACCELERATION, 0, math.inf)),
                   min(get(od.PROFILE_DECELERATION, 0, get(od.PROFILE_ACCELERATION)),
                       get(od.MAX_DECELERATION, 0, math.inf)))
        if self.faults.jammed:
            # Held fast, and the drive's position loop holds its demand with it: no fault.
            self.slide.stop()
            self._demand, self._demand_velocity = self.slide.position, 0.0
            return
        if self.faults.stalled:
            # The demand runs on; the slide does not move.
            demand = ProfileMotion(self._demand)
            demand.velocity = self._demand_velocity
            demand.step(dt, self._target, *profile)
            self._demand, self._demand_velocity = demand.position, demand.velocity
            self.slide.stop()
            if abs(self._demand - self.slide.position) > get(od.FOLLOWING_ERROR_WINDOW):
                self._following_error = True
                self.fault(EMCY_FOLLOWING_ERROR)
            return
        self.slide.step(dt, self._target, *profile)
        self._demand, self._demand_velocity = self.slide.position, self.slide.velocity

    def update_statusword(self):
        """Write the statusword (0x6041) of the current state and mode."""
        state = self.state
        word = sm.STATE_BITS[state] | sm.SW_REMOTE
        if state not in (State.SWITCH_ON_DISABLED, State.NOT_READY_TO_SWITCH_ON):
            word |= sm.SW_VOLTAGE_ENABLED
        if state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED):
            word |= sm.SW_QUICK_STOP
        at_rest = self.slide.velocity == 0.0
        if state is State.QUICK_STOP_ACTIVE and at_rest:
            word |= sm.SW_TARGET_REACHED            # CiA 402: standstill in quick stop
        if state is State.OPERATION_ENABLED:
            mode = self.store.get(od.MODES_OF_OPERATION_DISPLAY)
            if mode == od.PROFILE_POSITION_MODE:
                if self._set_point_acknowledged:
                    word |= sm.SW_SET_POINT_ACKNOWLEDGE
                if at_rest and (self._target is None or self.slide.position == self._target
                                or self._controlword & sm.CW_HALT):
                    word |= sm.SW_TARGET_REACHED
                if self._internal_limit:
                    word |= sm.SW_INTERNAL_LIMIT
            elif mode == od.HOMING_MODE:
                if self._homing is Homing.DONE:
                    word |= sm.SW_HOMING_ATTAINED | sm.SW_TARGET_REACHED
                elif self._homing is None and at_rest:
                    word |= sm.SW_TARGET_REACHED
                if self._homing_error:
                    word |= sm.SW_HOMING_ERROR
        if self._following_error:
            word |= sm.SW_FOLLOWING_ERROR
        self.store.put(od.STATUSWORD, 0, word)
        if od.VELOCITY_ACTUAL_VALUE in self.store.dictionary:
            self.store.put(od.VELOCITY_ACTUAL_VALUE, 0, int(round(self.slide.velocity)))
