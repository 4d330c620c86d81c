"""
``ros2 run crossstrip_ros driver``: node ``crossstrip_driver``, the two slides over CAN.

A thin shell around :class:`crossstrip_ros.driver.SlideMaster`: parameters in, joint states,
diagnostics and the driver's state out, commands and services passed on. The control cycle (the
master's step, joint states, driver_state, diagnostics) runs on a thread of its own, outside the
executor, and is the one owner of the master: every other thread hands it work
(:mod:`crossstrip_ros.driver.requests`), and nothing a client asks for can delay it. Commands
and stops are taken in callback groups of their own, which no parameter write, transition or
waiting call shares. A service waits for what it started (``recover`` answers when the drives
are ready for motion) on a Future the cycle completes, never without a deadline. Our heartbeat
goes out only while the cycle completes its steps; steps that keep raising fail it closed.

A lifecycle node: configure opens the bus, boots and configures the drives (they stay
disabled); activate enables them and homes when due; deactivate quick-stops and disables;
cleanup leaves the drives pre-operational and closes the bus. With ``autostart`` (the default)
it configures and activates itself once spun, so ``ros2 run`` gives a driver ready for motion.
"""

import sys
import threading
import time

from crossstrip_ros.canbus import BusError
from crossstrip_ros.driver import SlideMaster
from crossstrip_ros.driver.cycle import CycleThread
from crossstrip_ros.driver.requests import Requests
from crossstrip_ros.driver.session import default_path, SessionRecord
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.discovery import announce_often
from crossstrip_ros.nodes.driver_commands import Commands
from crossstrip_ros.nodes.driver_commissioning import Commissioning
from crossstrip_ros.nodes.driver_parameters import LiveParameters, master_config, \
    MAX_WAITING_CALLS, MAX_WAITING_STOPS, NAME, PARAMETERS, STATE_REPUBLISH, SUMMARY, TOPICS
from crossstrip_ros.nodes.driver_reports import Reports
from crossstrip_ros.nodes.driver_services import Services
from crossstrip_ros.nodes.driver_shutdown import Shutdown
from crossstrip_ros.nodes.inline_executor import InlineCallbackGroup
from crossstrip_ros.nodes.lifetime import destroyed_if_it_fails
from crossstrip_ros.nodes.parameters import declare_all
from crossstrip_ros.nodes.process import run, StartupError
from crossstrip_ros.nodes.transitions import guard_change_state, reported
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory


class DriverNode(Commands, Services, Commissioning, Reports, LiveParameters, Shutdown,
                 LifecycleNode):
    """
    Node crossstrip_driver: the lifecycle and the control cycle.

    Its parts, each a module of its own: the commands (driver_commands), the services and
    their waiting (driver_services), what the cycle publishes (driver_reports), the
    run-time parameters (driver_parameters), and the stop at its end (driver_shutdown).
    """

    NEEDS_THREADS = True      # its transitions wait for the drives (see process.Spinner)
    # Waiting calls hold an executor thread each, bounded: the waiting enable/home/recover and
    # stop calls, a transition or a parameter call (the default group), autostart, and one
    # spare (the commands' group runs in the executor's own thread: nodes/inline_executor.py).
    EXECUTOR_THREADS = MAX_WAITING_CALLS + MAX_WAITING_STOPS + 3

    def __init__(self, bus=None, **node_kwargs):
        super().__init__('crossstrip_driver', **node_kwargs)
        # What destroy_node needs, before anything can fail.
        self._requests = Requests()             # work for the cycle, from any thread
        self._calls_lock = threading.Lock()     # the executor's counts of waiting calls
        self._calls = []                        # the verbs of the service calls waiting
        self._stops_waiting = 0
        self._waiters = []                      # the cycle's: calls waiting for a condition
        self._stopping = ''                     # release_waiting: why nothing waits any more
        self._cycle = None                      # started last
        self._releasing = None                  # the shutdown stop's answer, while it runs
        with destroyed_if_it_fails(self):
            self.values = declare_all(self, PARAMETERS)
            master_config(self.values)              # bad parameters stop the node here, not later
            self._bus = bus
            # The cycle's own, from here on (transitions and calls hand it work).
            self.master = None                      # from configure to cleanup
            self.session = None
            self._active = False
            self._not_configured = 'unconfigured (lifecycle): configure the node'
            self._trajectory = None
            self._published_state = None
            self._asserted = -float('inf')
            self._state_sent = -float('inf')
            self._diagnosed = -float('inf')
            self._emcys_shown = ()
            self._rejections = 0
            self._last_rejection = ''
            self._halt_at_start = False             # halt came while autostart was configuring
            self._halts = 0                         # halts done (one in activate: no failure)
            # The transitions' own.
            self._setup_error = ''                  # why the last configure could not open the bus
            self._autostarting = False
            self.transition_error = 'a transition failed'    # what the last one raised
            self.finished = False                   # lifecycle shutdown: the process may end
            self.failure = None                     # what ends the process (raised by the Spinner)
            commands, stops = InlineCallbackGroup(), ReentrantCallbackGroup()
            services = ReentrantCallbackGroup()
            self.joint_states = self.create_publisher(JointState, 'joint_states', qos.JOINT_STATES)
            self.driver_state = self.create_publisher(DiagnosticStatus, 'driver_state',
                                                      qos.DRIVER_STATE)
            self.diagnostics = self.create_publisher(DiagnosticArray, 'diagnostics',
                                                     qos.DIAGNOSTICS)
            self.create_subscription(JointState, 'joint_command', self._on_joint_command,
                                     qos.COMMANDS, callback_group=commands)
            self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                                     qos.COMMANDS, callback_group=commands)
            self.create_service(SetBool, '~/enable', self._on_enable, callback_group=stops)
            self.create_service(Trigger, '~/halt', self._on_halt, callback_group=stops)
            self.create_service(Trigger, '~/home', self._service(self._home, 'home'),
                                callback_group=services)
            self.create_service(Trigger, '~/recover',
                                self._service(lambda: self.master.recover(), 'recover'),
                                callback_group=services)
            # Commissioning (doc/driver.md): a drive's dictionary by SDO, by joint name.
            from crossstrip_interfaces.srv import Nmt, SdoRead, SdoWrite
            self.create_service(SdoRead, '~/sdo_read', self._on_sdo_read,
                                callback_group=services)
            self.create_service(SdoWrite, '~/sdo_write', self._on_sdo_write,
                                callback_group=services)
            self.create_service(Nmt, '~/nmt', self._on_nmt, callback_group=services)
            self.add_on_set_parameters_callback(self._on_set_parameters)
            # The transitions wait on the control cycle: run them once the node is spun.
            self._autostart = self.create_timer(
                0.0, self._on_autostart, callback_group=MutuallyExclusiveCallbackGroup()) \
                if self.values['autostart'] else None
            # Until autostart has configured and activated (or failed), services wait for it:
            # a client that sees the driver come up must not be told it is inactive.
            self._started = threading.Event()
            if self._autostart is None:
                self._started.set()
            guard_change_state(self, self._transition_busy)
            self._cycle = CycleThread(self._on_cycle, 1.0 / self.values['state_rate'],
                                      name=f'{self.get_name()}-cycle',
                                      wake=self._requests.wake, on_wake=self._requests.run,
                                      on_failure=self._cycle_failed).start()

    def _transition_busy(self):
        """Return why a ChangeState request must wait ('' if it need not): autostart runs."""
        if not self._started.is_set():
            return 'autostart is configuring and activating the node; try again when it is done'
        return ''

    @property
    def _joints(self):
        return list(self.values['joint_names'])

    # -- lifecycle (the executor's threads; each hands its work to the cycle) ----------------

    def _on_autostart(self):
        if self._autostart.is_canceled():
            return
        self._autostart.cancel()
        try:
            self._autostarting = True
            configured = self.trigger_configure()
            self._autostarting = False
            if configured is not TransitionCallbackReturn.SUCCESS:
                if self._setup_error:
                    # As a bad parameter: the interface or the dictionaries do not fit; stop
                    # (the Spinner raises it in the main thread).
                    self.failure = StartupError(self._setup_error)
                return
            self.trigger_activate()
        finally:
            self._started.set()

    @reported
    def on_configure(self, state):
        """Open the bus, boot and configure the drives; answer once they are (disabled)."""
        config = master_config(self.values)
        self._setup_error = ''
        try:
            session = SessionRecord(self.values['session_file'] or default_path(
                self.get_fully_qualified_name(), config.can_interface, config.can_channel))
            unclean = session.unclean_stop()
            master = SlideMaster(config, bus=self._bus,
                                 home_on_start=self.values['home_on_start'],
                                 unclean_stop=unclean, enable_after_boot=False)
            # Written before the drives start: a record that cannot be written stops here,
            # before any drive is touched, and a stop during the boot counts as unclean.
            try:
                session.mark_running()
            except OSError:
                master.shutdown()            # closes the bus it opened (ours alone so far)
                raise
        except (BusError, ValueError, OSError) as error:
            self._setup_error = str(error)
            # Starting by itself, the node stops with this error (one line, see run()).
            return self._failed('configure', self._setup_error, log=not self._autostarting)
        self._log(
            'info', f'booting drives {list(self.values["node_ids"])} on {config.can_interface}:'
            f'{config.can_channel}; joint limits q1 {list(self.values["q1_limits"])}, '
            f'q2 {list(self.values["q2_limits"])} m; homing method '
            f'{self.values["homing_method"]}'
            + (f'; {unclean}: not homing by itself' if unclean else ''))

        installed = []

        def install():
            self.master, self.session = master, session
            installed.append(master)
            master.start()
            return self._until('configure', self._configured, self.values['service_timeout'])

        ok, message = self._ask(install, self.values['service_timeout'])
        if not ok:
            if installed:
                self._close_master()
            else:                           # the cycle never took it: it is ours alone
                master.shutdown()
            return self._failed('configure', message)
        return TransitionCallbackReturn.SUCCESS

    @reported
    def on_activate(self, state):
        """
        Enable the drives (and home them when due); answer once ready for motion.

        Drives in fault stay so, as at any other time, until ``recover``: the node is active
        and says so on driver_state (a fault is never reset without being asked).
        """
        timeout = self.values['service_timeout']
        autostarting = not self._started.is_set()

        def activate():
            if self._halt_at_start and autostarting:
                return False, ('halt was called while autostart configured the drives; '
                               'activate the node to enable them')
            self._active = True
            self.master.enable_after_boot = True     # a recover's reboot enables again
            if self.master.state is DriverState.FAULT:
                return True, f'activate: {self.master.reason}'
            halts = self._halts
            accepted, message = self.master.enable(True)
            if not accepted:
                return False, message
            return self._until('activate', lambda: self._activated(halts), timeout)

        def undo():
            if self.master is not None:
                self._active = False
                self.master.enable_after_boot = False
                self.master.enable(False)

        ok, message = self._ask(activate, timeout)
        if not ok:
            self._ask(lambda: undo() or (True, ''), timeout)
            return self._failed('activate', message)
        self._log('info' if message.startswith('activate: ready') else 'warning', message)
        return TransitionCallbackReturn.SUCCESS

    def _activated(self, halts):
        if self.master.state is DriverState.FAULT or (
                self.master.state is DriverState.HALTED and self._halts != halts):
            # A fault, or a halt called while activating: active, and driver_state says why.
            return True, f'activate: {self.master.reason}'
        return self._ready_for_motion('activate', not_homed_ok=True)

    @reported
    def on_deactivate(self, state):
        """Quick-stop, then disable the drives at standstill."""
        timeout = self.values['service_timeout']

        def deactivate():
            self._active = False
            self._trajectory = None
            self.master.enable_after_boot = False
            accepted, message = self.master.enable(False)
            if not accepted:
                return False, message
            return self._until('deactivate', lambda: self._disabled('deactivate'), timeout)

        def stay_active():
            # rclpy takes the node back to active: so must the driver (halt works on).
            self._active = True
            return True, ''

        ok, message = self._ask(deactivate, timeout)
        if not ok:
            self._ask(stay_active, timeout)
            return self._failed('deactivate', message)
        self._log('info', f'deactivated: {message}')
        return TransitionCallbackReturn.SUCCESS

    @reported
    def on_cleanup(self, state):
        """Leave the drives pre-operational and close the bus."""
        self._close_master('unconfigured (lifecycle): configure the node')
        return TransitionCallbackReturn.SUCCESS

    @reported
    def on_shutdown(self, state):
        """Stop as at Ctrl-C (quick stop, disable, pre-operational, bus closed), then end."""
        self._close_master()
        self.finished = True          # the process ends once this transition has answered
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        """Stop the drives and start over unconfigured (a transition raised)."""
        self._close_master(f'unconfigured (lifecycle): {self.transition_error}; the drives '
                           f'were stopped')
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self):
        """Stop the control cycle; destroy the node and its lifecycle state machine."""
        self.release_waiting()
        if self._cycle is not None:
            self._cycle.stop()
        super().destroy_node()
        # rclpy's LifecycleNode leaves its state machine alive, and with it the rcl node and
        # the context's DDS participant, until the garbage collector frees it -- which after
        # gc.freeze() it never does. Leaked participants take the low participant ids that
        # localhost-only discovery probes, and later processes stop finding each other.
        self._state_machine.destroy_when_not_in_use()

    def _failed(self, transition, reason, log=True):
        if log:
            self._log('error', f'{transition} failed: {reason}')
        if transition == 'configure':
            why = f'unconfigured (lifecycle): configure failed: {reason}'

            def unconfigured():
                if self.master is None:
                    self._not_configured = why
            self._requests.post(unconfigured)
        return TransitionCallbackReturn.FAILURE

    def _configured(self):
        # Booted and configured: every drive started. A drive that reports a fault after its
        # boot is configured all the same (recover resets it); one that never booted is not.
        state, axes = self.master.state, self.master.axes
        if state is DriverState.STARTING or any(a.busy for a in axes):
            return None
        if state is DriverState.FAULT and not all(a.operational for a in axes):
            # Not "call recover": the node stays unconfigured, where recover cannot help.
            config = self.master.config
            return False, (f'fault: {self.master.fault}; check the bus '
                           f'({config.can_interface}:{config.can_channel}), the node ids of '
                           f'the drives {[a.node_id for a in config.axes]} and their power, then '
                           f'configure again')
        return True, 'configured'

    def _refusal(self):
        """Return why motion is refused by the node's lifecycle state, or '' when active."""
        if self.master is None:
            return self._not_configured
        if not self._active:
            return 'inactive (lifecycle): activate the node to enable the drives'
        return ''

    # -- the cycle ------------------------------------------------------------------------

    def _on_cycle(self):
        """One control cycle, on the cycle's thread: step, publish, answer waiting calls."""
        try:
            self._cycle_once()
        except Exception:              # noqa: B902 - quiet only once ROS has shut down
            if not self.context.ok():
                return
            raise

    def _cycle_once(self):
        self._requests.run()
        events = self.master.step() if self.master is not None else []
        # Logged before a waiting transition or call is answered: the log keeps their order.
        self._log_events(events)
        if self.master is not None:
            self._step_release()
        if self.master is not None:
            self._play_trajectory()
            self._publish_joint_states()
        now = time.monotonic()
        self._publish_state(republish=now - self._state_sent >= STATE_REPUBLISH)
        emcys = tuple(a.last_emcy for a in self.master.axes) if self.master else ()
        if now - self._diagnosed >= 1.0 / self.values['diagnostics_rate'] or \
                emcys != self._emcys_shown:
            self._emcys_shown = emcys           # a new EMCY is shown at once
            self._publish_diagnostics()
        if now - self._asserted >= qos.DRIVER_STATE_ASSERT:
            self._asserted = now
            self.driver_state.assert_liveliness()
        self._answer_waiters()

    def _log_events(self, events):
        for level, message in events:
            if level == 'fatal':
                # The parameters do not fit the drives: stop, as for a bad parameter.
                self.failure = StartupError(message)
            self._log(level if level in ('error', 'warning') else
                      'error' if level == 'fatal' else 'info', message)

    def _cycle_failed(self, reason):
        """
        Fail closed: the cycle's steps keep raising (on its thread); say so, answer everyone.

        The master withholds our heartbeat for good and quick-stops what it can; every call
        waiting and every later request is answered with the reason at once.
        """
        self._requests.close(f'{reason}; the driver failed closed')
        if self.master is not None:
            self._log_events(self.master.fail_closed(reason))
        self._trajectory = None
        self._fail_waiters(f'{reason}; the driver failed closed')
        try:
            self._publish_state(republish=True)
        except Exception as error:      # noqa: B902 - what made the cycle fail may be this
            self._log('error', f'driver_state not published: {type(error).__name__}: {error}')


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros driver``."""
    announce_often()                # before rclpy starts: late joiners find the driver at once
    return run(DriverNode, argv, NAME, SUMMARY, PARAMETERS, TOPICS)


if __name__ == '__main__':
    sys.exit(main())
