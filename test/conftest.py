"""Test session set-up: loopback-only DDS and one ROS domain id for the whole session.

Every test process (and every node process a test starts, which inherits this environment)
runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the session's own ROS_DOMAIN_ID, so no
discovery traffic leaves loopback and parallel sessions never cross-talk; and with the
package's Fast DDS discovery profile, as the nodes and tools use it by default.
"""
import os
import signal

from scara_smc.nodes.ros_env import (
    claim_domain_id,
    remove_stale_shm_segments,
    use_discovery_profile,
)

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
use_discovery_profile(os.environ)
remove_stale_shm_segments()  # of participants killed by earlier sessions (Fast DDS)
# A session started as a background job (a shell without job control, as a CI script's, runs
# it with SIGINT ignored) would hand the ignore on to every process it starts, across exec: a
# SIGINT a test sends to a node before the node's entry point has installed its handler
# (its interpreter's start, 0.1-0.3 s) would be lost and the node run on. With a handler
# here, the children start with the default disposition.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from scara_smc.nodes.runtime import SUPERVISOR_ENV  # noqa: E402
from scara_smc.rt.process_threads import real_time_threads  # noqa: E402

# Every process this session starts carries this mark in its environment, whatever domain id
# it chooses itself: a real-time thread of a marked process still running after a test is a
# runaway left behind, and fails that test.
SESSION_MARK = 'SCARA_SMC_TEST_SESSION'
os.environ[SESSION_MARK] = str(os.getpid())
# ... and every node it starts stops by itself once this process is gone (as under
# experiment): a session that dies leaves no node behind on a domain id that the next
# session may claim.
os.environ.setdefault(SUPERVISOR_ENV, str(os.getpid()))
_MARK = f'{SESSION_MARK}={os.getpid()}'.encode()
# a test's processes may take this long to end after it (nodes flush for up to 3 s)
_LEFT_BEHIND_GRACE_S = 20.0


def real_time_threads_left() -> dict[int, list[str]]:
    """pid -> 'name[tid]' of the real-time threads of this session's other processes."""
    found: dict[int, list[str]] = {}
    runtime = sys.modules.get('scara_smc.nodes.runtime')
    # this process's own watchdog (of the observers' real-time threads) lives as long as it
    own = {os.getpid(), *_slow_host_pids,
           *(w.child for w in getattr(runtime, '_worker_watchdogs', []))}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) in own:
            continue
        try:
            if _MARK not in (entry / 'environ').read_bytes().split(b'\0'):
                continue
            if threads := real_time_threads(int(entry.name)):
                found[int(entry.name)] = threads
        except OSError:
            continue
    return found


@pytest.fixture(autouse=True)
def no_real_time_thread_left_behind():
    """After each test: no process of the session may keep a real-time thread. One that
    does is killed (a spinning one would freeze the machine) and the test fails."""
    yield
    deadline = time.monotonic() + _LEFT_BEHIND_GRACE_S
    left = real_time_threads_left()
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = real_time_threads_left()
    if left:
        for pid in left:
            try:
                os.kill(pid, 9)
            except OSError:
                pass
        pytest.fail(f'real-time threads left running after the test (killed): {left}')


@pytest.fixture(scope='module')
def ros_context():
    """rclpy initialised for a whole module (``pytestmark = pytest.mark.usefixtures(
    'ros_context')``): its nodes and observers share the default context."""
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture(autouse=True)
def rclpy_shut_down_after_each_test():
    """A test that failed between its own rclpy.init() and shutdown must not leave the
    default context initialised: every later test's rclpy.init() would then fail. (A
    context a module's fixture initialised before the test is left to that fixture.)"""
    rclpy = sys.modules.get('rclpy')
    initialised_before = rclpy is not None and rclpy.ok()
    yield
    rclpy = sys.modules.get('rclpy')
    if not initialised_before and rclpy is not None and rclpy.ok():
        rclpy.try_shutdown()


def pytest_addoption(parser):
    parser.addoption('--slow-host', type=float, default=float(os.environ.get(
                     'SCARA_SMC_SLOW_HOST', '1')), metavar='FACTOR',
                     help='run the session on an emulated host FACTOR times slower '
                          '(bench/slow_host.py: a top-priority spinner per CPU)')


_slow_host_pids: set[int] = set()


@pytest.fixture(autouse=True, scope='session')
def slow_host(request):
    """The whole session on an emulated slower host when --slow-host FACTOR > 1."""
    factor = request.config.getoption('--slow-host')
    if factor <= 1.0:
        yield None
        return
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'bench'))
    from slow_host import SlowHost
    with SlowHost(factor) as host:
        _slow_host_pids.update(host.pids)
        yield host
    _slow_host_pids.clear()
