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


# A test process's ROS domain ids: a block of DOMAIN_BLOCK ids of its own in 104..223, above
# start.sh's automatic ids (1..100: run_motion.sh's graphs), held by a lock file while the
# process lives, so pytest-xdist workers and concurrent runs on one host never share an id.
DOMAIN_BLOCK = 20
DOMAIN_BLOCKS = range(104, 232 - DOMAIN_BLOCK + 1, DOMAIN_BLOCK)
# Each file's offset in the block: a file's graph never reuses an id a previous file's graph
# (perhaps still exiting) had in this process.
DOMAIN_OFFSETS = {'sim_graph': 0, 'sim_requests': 1, 'phase_manager': 2, 'fuzz': 3, 'wbic': 4,
                  'planner_service': 5, 'faults': 6, 'faults_other': 7, 'mpc_node': 8,
                  'start_pose': 9, 'recording': 10}    # recording: 10..16, one per test
_block = None


def domain_id_for(user, k=0):
    """The ROS domain id of ``user`` (a DOMAIN_OFFSETS key; k: its k-th id) in this process."""
    global _block
    import fcntl
    if _block is None:
        lock_dir = os.path.join(os.environ.get('TMPDIR', '/tmp'), 'humanoid_ros_domains')
        os.makedirs(lock_dir, exist_ok=True)
        for first in DOMAIN_BLOCKS:
            handle = open(os.path.join(lock_dir, f'test_block_{first}.lock'), 'w')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            _block = (first, handle)    # the handle keeps the lock until the process exits
            break
        else:
            raise RuntimeError(f'every block of test ROS domain ids ({DOMAIN_BLOCKS}) is held '
                               f'by another test process on this host')
    offset = DOMAIN_OFFSETS[user] + k
    if offset >= DOMAIN_BLOCK:
        raise ValueError(f'{user}: id {k} is past the block of {DOMAIN_BLOCK}')
    return _block[0] + offset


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
