"""The sim's side streams published from a thread of their own, off the lock-step's path.

Each tick the sim publishes its RobotState (what the controller waits for) and four more
messages nobody in the loop reads (/joint_states, /odom, /battery, /actuator_state: the
recording, the evaluation and other ROS tools). Publishing a message to the subscribers of
other processes costs about as much as the two physics steps of a tick; done by the sim's own
thread it delayed every tick by that. Here the sim fills a set of messages and hands it to a
thread that publishes it, in order, while the controller computes the next command; the thread
runs on the CPUs the process was not pinned to (scripts/start.sh pins the sim to the lock-step's
CPU), so it never takes that CPU from the pair.

No message is dropped: when the thread is ``depth`` sets behind, the sim waits for it. A set
goes back to a pool once published, so the sim refills its messages instead of constructing
new ones each tick.
"""
import os
import queue
import threading


def leave_pinned_cpus():
    """Move the calling thread to the CPUs its process is not pinned to (no change when it
    may run on every CPU, or when the others are not the machine's to give: a cpuset)."""
    pinned = os.sched_getaffinity(0)
    others = set(range(os.cpu_count() or 1)) - pinned
    if others:
        try:
            os.sched_setaffinity(0, others)
        except OSError:
            pass


class SideStreamPublisher:
    """Publishes sets of messages ({name: message}, one publisher per name) from a thread.

    ``take()`` gives a set to fill (from the pool, or ``make()`` when every set is in use),
    ``publish(messages)`` hands it to the thread; ``close()`` publishes what is queued and
    stops the thread. ``on_error(error)`` is told of a publish that raised (the thread goes
    on with the next set).
    """

    # 64 sets: 0.13 s of 500 Hz ticks, far beyond what the other CPU's nodes hold a thread
    # for (an MPC solve or a recorder flush takes milliseconds).
    def __init__(self, publishers, make, on_error, depth=64):
        if depth < 1:
            raise ValueError(f'depth must be >= 1, not {depth}')
        self._publishers = dict(publishers)
        self._make = make
        self._on_error = on_error
        self._free = queue.SimpleQueue()
        self._pending = queue.Queue(maxsize=depth)
        self._closed = False
        self._thread = threading.Thread(target=self._run, name='sim_side_streams', daemon=True)
        self._thread.start()

    def take(self):
        """A message set to fill: one the thread has published, else a new one."""
        try:
            return self._free.get_nowait()
        except queue.Empty:
            return self._make()

    def publish(self, messages):
        """Queue a filled set for the thread (waits while ``depth`` sets are queued)."""
        if self._closed:
            raise RuntimeError('the side stream publisher is closed')
        self._pending.put(messages)

    def close(self, timeout=2.0):
        """Publish the queued sets, then stop the thread (waits at most timeout s)."""
        if self._closed:
            return
        self._closed = True
        self._pending.put(None)
        self._thread.join(timeout)

    def _run(self):
        leave_pinned_cpus()
        while True:
            messages = self._pending.get()
            if messages is None:
                return
            for name, message in messages.items():
                try:
                    self._publishers[name].publish(message)
                except Exception as error:  # noqa: BLE001 - told to the node, the thread goes on
                    self._on_error(error)
            self._free.put(messages)
