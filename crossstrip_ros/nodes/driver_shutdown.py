"""
How the driver node stops the drives at its end, and records what they did.

Cleanup, lifecycle shutdown, SIGINT and SIGTERM (``close``): the control cycle runs the stop
(:meth:`SlideMaster.begin_shutdown`, its steps, :meth:`SlideMaster.finish_shutdown`), keeps
publishing meanwhile, gives the master up and writes the session record from the
:class:`~crossstrip_ros.driver.master_shutdown.ShutdownReport`: ``stopped`` only when every
drive was seen to stop and be disabled. A cycle that cannot run the stop (it failed closed, it
stopped) leaves it to the caller once it is sure the cycle no longer runs; one that hangs is not
overridden. :class:`Shutdown` is a part of :class:`DriverNode`.
"""

from concurrent.futures import Future
import time

from crossstrip_ros.driver.master_shutdown import ShutdownReport
from crossstrip_ros.nodes.driver_parameters import REQUEST_TIMEOUT
from crossstrip_ros.nodes.driver_services import STOPPING
from crossstrip_ros.nodes.logs import after_shutdown, BACKGROUND

RELEASE_MARGIN = 1.0      # s past the shutdown stop's own bound before close() gives up on it


class Shutdown:
    """The stop at the driver node's end (a part of DriverNode)."""

    def _close_master(self, not_configured=None):
        """Stop the drives and close the bus (any state); record what the drives did."""
        return self._release(not_configured)

    def _release(self, not_configured=None):
        """
        Have the cycle stop the drives and give the master up; return the ShutdownReport.

        The cycle runs the shutdown stop (quick stop, disable at standstill, pre-operational,
        bus closed) and keeps publishing meanwhile. A cycle that cannot (it failed closed, or
        it stopped) leaves it to this thread once it is sure the cycle no longer runs; one that
        hangs is not overridden: the drives fault on their heartbeat consumer, and the record
        says that the stop was not seen.
        """
        def begin():
            if not_configured is not None:
                self._not_configured = not_configured     # shown once the master is gone
            if self.master is None:
                return None
            self._trajectory = None
            self._fail_waiters(STOPPING)
            self._releasing = Future()
            return self.master.begin_shutdown(), self._releasing

        if self._cycle is not None and self._cycle.running:
            try:
                started = self._requests.post(begin, first=True).result(REQUEST_TIMEOUT)
            except Exception as error:      # noqa: B902 - closed, timed out: taken over below
                started = error
            if started is None:
                return None
            if isinstance(started, tuple):
                bound, answer = started
                try:
                    return answer.result(max(bound - time.monotonic(), 0.0) + RELEASE_MARGIN)
                except Exception as error:  # noqa: B902 - the cycle did not finish it
                    started = error
            self._log('error', f'the control cycle did not stop the drives ({started}); '
                               f'stopping them from here once it has ended')
            self._cycle.stop()
            if self._cycle.running:
                return self._record('the control cycle hangs: the stop was not seen; the '
                                    'drives fault on their heartbeat consumer')
            if not_configured is not None:
                self._not_configured = not_configured     # the cycle has ended: ours now
        master, self.master = self.master, None
        report = master.shutdown() if master is not None else None
        return None if report is None else self._record(report)

    def _step_release(self):
        """Finish the shutdown stop once it is over (the cycle's thread)."""
        if self._releasing is None or not self.master.advance_shutdown():
            return
        report = self.master.finish_shutdown()
        self.master = None
        self._trajectory = None
        self._fail_waiters('the driver stopped')
        answer, self._releasing = self._releasing, None
        answer.set_result(None if report is None else self._record(report))

    def _record(self, report):
        """Write the session record from the ShutdownReport (or why none); return it."""
        if isinstance(report, str):
            report = ShutdownReport({}, report)
        try:
            if self.session is None:
                pass
            elif report.clean:
                self.session.mark_stopped(report.joints)
            else:
                self.session.mark_unclean(report.unclean, report.joints)
        except OSError as error:
            self._log('error', f'could not record the stop in the session record: {error}')
        where = ', '.join(f'{k} {v:.6f} m' for k, v in report.joints.items()) or 'no drive heard'
        BACKGROUND.flush()
        # A logger of its own: after a signal the node's rosout publisher is already gone.
        # Named by the node's full name, so two drivers in two namespaces stay apart in the log.
        logger = after_shutdown(self.get_logger())
        if report.clean:
            logger.info(f'stopped: drives quick-stopped, disabled at standstill and '
                        f'pre-operational ({where})')
        else:
            logger.error(f'stopped, but not as it should: {report.unclean} ({where}); recorded '
                         f'as an unclean stop')
        return report

    def close(self):
        """Stop and disable the drives (Ctrl-C, SIGTERM, end of a test); record what they did."""
        if getattr(self, '_requests', None) is None:
            return
        self._release()
