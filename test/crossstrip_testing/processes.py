"""
The separate-process set-up for tests and benchmarks.

A python-can-remote hub on loopback, ``slide_sim`` on it, and nodes as their own processes --
as a lab runs them on real hardware.

Everything binds to 127.0.0.1, and children inherit the caller's ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE (the test session sets both).
"""

import os
import signal
import socket
import subprocess
import sys
import time

import crossstrip_ros
from crossstrip_testing.isolation import claim_port

SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(crossstrip_ros.__file__)))


def _listening(port):
    with socket.socket() as probe:
        return probe.connect_ex(('127.0.0.1', port)) == 0


def environment(**extra):
    """Return the environment for a child: this source tree first on PYTHONPATH."""
    path = os.pathsep.join(p for p in (SOURCE_ROOT, os.environ.get('PYTHONPATH', '')) if p)
    env = dict(os.environ, PYTHONPATH=path, PYTHONUNBUFFERED='1')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.update(extra)
    return env


def cpu_seconds(pid):
    """Return the user + system CPU seconds a process (all its threads) has used, from /proc."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def idle_cpu(process, seconds, settle=2.0, homed_q2=0.035):
    """
    Return the CPU (cores) a stack's process uses at rest, once homed, over ``seconds``.

    Homed is the first ``joint_states`` whose q2 reads ``homed_q2`` (m); ``settle`` s after it
    (homing's and discovery's last traffic) the process's CPU time is read, and again after
    ``seconds`` while nothing here is spun.
    """
    from crossstrip_ros.nodes import qos
    from crossstrip_testing.rig import spin_until
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('idle_cpu', context=context)
    states = []
    node.create_subscription(JointState, 'joint_states', states.append, qos.JOINT_STATES)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if not spin_until(executor, lambda: states and abs(
                states[-1].position[1] - homed_q2) < 1e-9, 30.0):
            raise RuntimeError('the stack did not come up homed within 30 s')
        spin_until(executor, lambda: False, settle)     # window: homing's last traffic passes
        before, start = cpu_seconds(process.pid), time.monotonic()
        time.sleep(seconds)                 # duration: the measurement's (nothing spun here)
        return (cpu_seconds(process.pid) - before) / (time.monotonic() - start)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def sourced(install):
    """Return the environment `source <install>/setup.bash` leaves (every package in it)."""
    done = subprocess.run(['bash', '-c', f'source {install}/setup.bash && env -0'],
                          check=True, capture_output=True, timeout=60)
    return dict(line.split('=', 1) for line in done.stdout.decode().split('\0') if '=' in line)


class Hub:
    """
    A python-can-remote hub on 127.0.0.1 (the CAN bus of the separate processes).

    On a port of this process's own (:func:`crossstrip_testing.isolation.claim_port`): a port
    someone else took is seen when the hub ends at once, and the next is claimed.
    """

    def __init__(self, timeout=15.0, attempts=5, linger=0.0):
        for _ in range(attempts):
            self.port = claim_port()
            self.url = f'ws://127.0.0.1:{self.port}/'
            if _listening(self.port):
                continue                      # taken by a process that is not ours
            self.process = subprocess.Popen(
                [sys.executable, '-m', 'crossstrip_ros.slide_sim.hub', '--channel',
                 f'hub-{self.port}', '--port', str(self.port), '--linger', str(linger)],
                env=environment(),
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            deadline = time.monotonic() + timeout
            while not _listening(self.port) and self.process.poll() is None and \
                    time.monotonic() < deadline:
                time.sleep(0.05)                # pace: of probing the port, to a deadline
            if _listening(self.port) and self.process.poll() is None:
                return
            self.close()
        raise RuntimeError(f'the python-can-remote hub did not start ({attempts} ports tried)')

    def close(self):
        """Stop the hub."""
        stop(self.process)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def dds_threads(pid):
    """Return the names of a process's Fast DDS threads (dds.shm.*: shared memory)."""
    names = []
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/comm') as handle:
                names.append(handle.read().strip())
        except OSError:             # a thread that ended meanwhile
            pass
    return [name for name in names if name.startswith('dds.')]


def start_slide_sim(url, *arguments, stderr=subprocess.PIPE, commands=False):
    """
    Start ``slide_sim`` on the hub; return the Popen (its log on stderr).

    With ``commands`` its stdin takes fault commands (:func:`command`).
    """
    extra = ['--commands'] if commands else []
    return subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.slide_sim.main',
                             '--interface', 'remote', '--channel', url, *extra, *arguments],
                            env=environment(), stdout=subprocess.DEVNULL, stderr=stderr,
                            stdin=subprocess.PIPE if commands else None, text=True)


def command(slide_sim, line):
    """Send one fault command to a ``slide_sim`` started with ``commands=True``."""
    slide_sim.stdin.write(line + '\n')
    slide_sim.stdin.flush()


NODE_MODULES = {'driver': 'crossstrip_ros.nodes.driver_node',
                'kinematics': 'crossstrip_ros.nodes.kinematics_node',
                'trajectory': 'crossstrip_ros.nodes.trajectory_node',
                'testbed': 'crossstrip_ros.demo.testbed'}


def start_node(name, *ros_args, stderr=subprocess.PIPE, env=None):
    """Start one of the package's nodes as a process with ``--ros-args ros_args``."""
    command = [sys.executable, '-m', NODE_MODULES[name]]
    if ros_args:
        command += ['--ros-args', *ros_args]
    return subprocess.Popen(command, env=environment(**(env or {})),
                            stdout=subprocess.DEVNULL, stderr=stderr, text=True)


def ros_args(parameters):
    """Return ``-p name:=value`` arguments for a dict of parameters."""
    out = []
    for name, value in parameters.items():
        text = '[' + ', '.join(repr(v) for v in value) + ']' if isinstance(value, (list, tuple)) \
            else str(value).lower() if isinstance(value, bool) else repr(value)
        out += ['-p', f'{name}:={text}']
    return out


def driver_on_hub(url, *ros_args, **kwargs):
    """Start the driver process on the hub."""
    return start_node('driver', '-p', 'can_interface:=remote', '-p', f'can_channel:={url}',
                      *ros_args, **kwargs)


def stop(process, signum=signal.SIGTERM, timeout=20.0):
    """Stop a child with ``signum`` (SIGKILL after ``timeout``); return its exit status."""
    if process.stdin is not None:
        process.stdin.close()
    if process.poll() is None:
        process.send_signal(signum)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout)
    return process.returncode


def busy(count):
    """Start ``count`` CPU-bound processes (``python3 -c 'while True: pass'``); return them."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(count)]


def testbed_process_client(stack, name, *ros_args, timeout=60.0):
    """
    Start the testbed process and a client node spinning in a thread; return the client.

    Everything is closed by ``stack`` (an ExitStack). Returns once the driver says ready and
    the trajectory node takes ``tip_goal``; raises RuntimeError past ``timeout``.
    """
    import rclpy
    from crossstrip_ros.clients import spinning
    from crossstrip_testing.rig import Client
    from rclpy.executors import SingleThreadedExecutor

    testbed = start_node('testbed', *ros_args, stderr=subprocess.DEVNULL)
    stack.callback(lambda: stop(testbed))
    context = rclpy.Context()
    rclpy.init(context=context)
    stack.callback(lambda: rclpy.try_shutdown(context=context))
    client = Client(context, name)
    stack.callback(client.node.destroy_node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client.node)
    stack.callback(executor.shutdown)
    stack.enter_context(spinning(executor))
    deadline = time.monotonic() + timeout
    while not (client.driver_ready and client.goals.get_subscription_count()) \
            and time.monotonic() < deadline:
        time.sleep(0.05)                    # pace: of the probe, to a deadline
    if time.monotonic() >= deadline:
        raise RuntimeError(f'the testbed did not come up within {timeout} s')
    return client
