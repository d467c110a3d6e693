"""Topic and service names and the QoS of each, for every node of the graph.

QoS choices (documented once, used everywhere):
- state and commands (robot_state, joint_command, joint_states, odom, actuator_state,
  battery, mpc_solution): reliable, volatile, keep-last 50. Reliable because in lock-step a
  lost command or state stalls a tick; depth 50 so a recorder or a slow subscriber that falls
  a few ticks behind loses nothing.
- latest_state_qos: the same, keep-last 1, for nodes outside the lock-step that act on the
  newest state only (phase manager, landing MPC): a backlog there is lag, not data. At 500
  states/s the phase manager fell a full 50-deep queue (0.1 s of sim time) behind, and the
  WBIC got FLIGHT and LANDING 0.1 s late.
- latched facts (motion_plan, plan_ack, control_phase): reliable, transient-local, keep-last 1
  (the phase manager reads plan_ack deeper: one ack per consumer), so a node that starts late
  still gets the latest plan and phase.
- /clock: best-effort is rosgraph's default for /clock publishers in rclcpp; here it is
  reliable keep-last 10 (a recorder must see every tick; rclpy's time source subscribes with
  a compatible profile).
"""

ROBOT_STATE = '/robot_state'
JOINT_COMMAND = '/joint_command'
JOINT_STATES = '/joint_states'
ODOM = '/odom'
BATTERY = '/battery'
ACTUATOR_STATE = '/actuator_state'
CLOCK = '/clock'
MOTION_PLAN = '/motion_plan'
PLAN_ACK = '/plan_ack'
MPC_SOLUTION = '/mpc_solution'
CONTROL_PHASE = '/control_phase'
PLAN_MOTION_SERVICE = '/plan_motion'
EXECUTE_MOTION_ACTION = '/execute_motion'
RESET_SERVICE = '/sim/reset'
PUSH_SERVICE = '/sim/apply_push_disturbance'
# std_msgs/Header: the phase manager alive, stamped with the latest state it has stepped on
# (every HEARTBEAT_PERIOD_S of those stamps); the WBIC damps a motion when it stops.
PHASE_MANAGER_HEARTBEAT = '/phase_manager/heartbeat'
HEARTBEAT_PERIOD_S = 0.01

STREAM_DEPTH = 50


def latest_state_qos():
    """QoS of a state subscription that only wants the newest sample."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def stream_qos():
    """QoS of state and command streams."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos(depth=1):
    """QoS of latched facts (plan, phase). A subscription to a topic with several latched
    publishers (/plan_ack: one per consumer) needs a depth of at least their number: keep-last
    1 at the reader keeps only the newest sample, and the phase manager lost one of two acks
    that arrived 10 ms apart (2 of 6 graph runs)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def plan_ack_message(node_name, plan, stamp, reason=''):
    """The PlanAck a plan consumer publishes on PLAN_ACK for the MotionPlan it received:
    accepted when reason is empty (the plan is now held), else rejected with the reason."""
    from humanoid_msgs.msg import PlanAck
    ack = PlanAck()
    ack.header.stamp = stamp
    ack.node = node_name
    ack.plan_stamp = plan.header.stamp
    ack.motion = plan.motion
    ack.accepted = not reason
    ack.reason = reason
    return ack


def clock_qos():
    """QoS of /clock."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def spin_node(node, executor_kind='single', stop=None):
    """Spin a node until shutdown (or until threading.Event ``stop`` is set) with the chosen
    executor.

    'single' and 'multi' are the classic executors. 'events' is rclpy's experimental
    EventsExecutor, about half the CPU per message (docs/architecture.md, Executors); the sim, the
    WBIC, the MPC and the phase manager use it. With the Jazzy 7.1.6 wheel its spin()
    dispatches nothing, so it is spun in 0.1 s slices of spin_until_future_complete on a
    future that never completes (timers fire there too).
    """
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.task import Future
    if executor_kind == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    elif executor_kind == 'multi':
        executor = MultiThreadedExecutor()
    elif executor_kind == 'single':
        executor = SingleThreadedExecutor()
    else:
        raise ValueError(f'unknown executor {executor_kind!r}')
    executor.add_node(node)
    try:
        if executor_kind == 'events':
            never = Future()
            while node.context.ok() and not (stop is not None and stop.is_set()):
                executor.spin_until_future_complete(never, timeout_sec=0.1)
        else:
            executor.spin()
    finally:
        executor.remove_node(node)


def run_node(node_class, args=None, executor_kind='single'):
    """The console-script main of a node: init, spin until Ctrl-C/SIGTERM, clean shutdown.

    With the events executor, SIGINT/SIGTERM only set a flag that ends the spin between
    callbacks, so no callback runs on a context already shut down (rclpy's own handler shuts
    it under a running callback: 'publisher's context is invalid').
    """
    import signal
    import threading

    import rclpy
    import rclpy.signals
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException
    stop = None
    if executor_kind == 'events':
        rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    else:
        rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        spin_node(node, executor_kind, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # A callback that was running when SIGINT/SIGTERM shut the context down.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
