"""Start a graph through scripts/start.sh for a test, and a probe node inside the test process.

Each graph runs on its own ROS domain id so tests never cross-talk; the whole process group is
stopped (SIGTERM, then SIGKILL) when the test ends, whatever happens.
"""
import contextlib
import os
import signal
import subprocess
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
START = os.path.join(ROOT, 'scripts', 'start.sh')


def free_domain_id(base=200):
    """A domain id for this test process (200..231), shared by the graph and the probe."""
    return base + os.getpid() % 32


@contextlib.contextmanager
def running_graph(run_dir, nodes, domain_id, params=(), extra_args=()):
    """Run scripts/start.sh with the given nodes; yield the Popen. Stops it on exit."""
    args = [START, '--run-dir', str(run_dir), '--nodes', ','.join(nodes), '--domain-id',
            str(domain_id)]
    for param in params:
        args += ['--param', param]
    args += list(extra_args)
    log = open(os.path.join(str(run_dir), 'start.out'), 'w') if os.path.isdir(
        str(run_dir)) else subprocess.DEVNULL
    process = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                               start_new_session=True)
    try:
        yield process
    finally:
        stop_graph(process)


def stop_graph(process, timeout=8.0):
    """SIGTERM the start script; returns the seconds it took to exit."""
    if process.poll() is not None:
        return 0.0
    start = time.monotonic()
    with contextlib.suppress(ProcessLookupError):
        process.send_signal(signal.SIGTERM)
    try:
        process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pass
    elapsed = time.monotonic() - start
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        process.wait(timeout=2.0)
    return elapsed


def process_group_alive(pgid):
    """True if any process of the group is still alive."""
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


def spin_until(node, predicate, timeout):
    """Spin a node until predicate() is true or timeout (s); returns predicate()."""
    import rclpy
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        rclpy.spin_once(node, timeout_sec=0.05)
    return predicate()
