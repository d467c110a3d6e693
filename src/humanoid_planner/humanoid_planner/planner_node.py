"""The /plan_motion service node: a thin shell around humanoid_planner.planner.Planner.

* Parameters: every tunable of PlannerSettings (+ weights.<block>, motions_file, queue_size,
  prebuild, plan_cache_dir), loaded from config/planner.yaml (``--ros-args --params-file``),
  checked by an on-set callback (a bad value is refused with the reason).
* Requests: validated at once in the service callback (unknown motion or mode, parameter out of
  range, names/values of different lengths, NaN, bad time limit, a measured start that is not a
  robot's numbers): ``success: false`` and the
  reason, without touching the solver. Identical requests are answered from the cache
  (stats.from_cache): this process's, or with plan_cache_dir the plans kept on disk by earlier
  planner processes (humanoid_planner.plan_cache; scripts/start.sh sets build/plan_cache).
  Others go to one worker thread through a bounded queue (queue_size): a request that finds
  the queue full is refused with a clear answer, never dropped.
* The service runs in a ReentrantCallbackGroup on a MultiThreadedExecutor, so a waiting request
  never blocks validation answers or other callbacks.
* The latest successful plan is published on /motion_plan (latched QoS).
"""

import math
import os
import queue
import threading
from dataclasses import dataclass, field, replace

import rclpy
from humanoid_description.graph import MOTION_PLAN, PLAN_MOTION_SERVICE, latched_qos
from humanoid_msgs.msg import MotionPlan
from humanoid_msgs.srv import PlanMotion
from humanoid_description.parameters import ParameterSet, Spec
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from humanoid_planner.conversion import plan_to_msg
from humanoid_planner.plan_cache import PlanCache
from humanoid_planner.planner import DEFAULT_WEIGHTS, Planner, PlannerSettings

NODE_NAME = 'planner_node'
_INT_SETTINGS = ('max_iterations', 'cache_size')


@dataclass
class _Job:
    task: object
    mode: str
    request: object
    start: tuple = None    # (base position, base quaternion xyzw, joints) of a measured start
    done: threading.Event = field(default_factory=threading.Event)
    plan: object = None
    error: str = ''


_TEXT = {
    'friction_coefficient': 'mu of the contact friction pyramid',
    'nominal_bus_voltage': 'V, full battery',
    'bus_droop_margin': 'V planned below nominal for the AAKD torque-speed lines',
    'torque_margin': "AAKD's share of the linear torque limits",
    'max_contact_force': 'N, f_z bound per point contact',
    'min_contact_force': 'N, f_z floor per point contact in stance',
    'max_joint_acceleration': 'rad/s^2, |qdd| bound per joint',
    'max_flight_hip_adduction': 'rad, most hip adduction in flight',
    'min_flight_foot_separation': 'm, least left-right toe / heel distance in flight',
    'min_stance_base_height': 'm, base origin above the start surface in stance',
    'min_stance_forearm_height': 'm, forearms over the start surface, measured-start stance',
    'touchdown_hip_yaw_limit': 'rad, |hip yaw| at the touchdown knot',
    'touchdown_hip_abduction_limit': 'rad, largest hip ab/ad at touchdown',
    'terminal_posture_weight': 'x joint_position weight at the touchdown knot',
    'acceleration_smoothing': 'weight of the joint / base acceleration term',
    'time_limit_s': 'default and largest CPU time of a request\'s solve, s',
    'max_iterations': 'IPOPT iteration limit',
    'tolerance': 'IPOPT tol and constr_viol_tol',
    'residual_tolerance': 'largest dynamics / continuity gap of an accepted plan',
    'cache_size': 'plans kept for identical requests',
}
# 100 waiting requests: each is one solve of up to time_limit_s; more is a client's bug.
QUEUE_SIZE_MAX = 100


def measured_start(request):
    """(base position, base quaternion xyzw, joint positions) of a request's measured start, or
    None when it has none (empty start_joint_position: from the stand pose)."""
    if not len(request.start_joint_position):
        return None
    pose = request.start_base_pose
    return ((pose.position.x, pose.position.y, pose.position.z),
            (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w),
            tuple(request.start_joint_position))


def parameter_specs():
    """The Spec of every planner_node parameter (config/planner.yaml holds the values)."""
    specs = {name: Spec(_TEXT[name], *PlannerSettings.RANGES[name])
             for name in PlannerSettings.scalar_names()}
    specs.update({f'weights.{name}': Spec(f'eq. (8) weight of the {name} block of X_k', 0.0,
                                          1.0e6) for name in DEFAULT_WEIGHTS})
    specs.update({
        'motions_file': Spec("motion library file ('' = config/motions.yaml)", read_only=True),
        'queue_size': Spec('requests waiting for the solver; more are refused', 1,
                           QUEUE_SIZE_MAX, read_only=True),
        'warm_up': Spec('build the robot model and the per-knot derivative blocks of every '
                        'orientation sequence at start, in the background', kind='bool',
                        read_only=True),
        'prebuild': Spec("motions whose NLPs are compiled at start ('' = none)", kind='str[]',
                         read_only=True),
        'plan_cache_dir': Spec("folder of plans kept between runs ('' = none)", read_only=True),
    })
    return specs


class PlannerNode(Node):
    """Serves /plan_motion and publishes /motion_plan."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # config/planner.yaml's values, each checked when set; a good change rebuilds the
        # PlannerSettings from all of them (a refused one changes nothing).
        self.params = ParameterSet(self, 'planner.yaml', parameter_specs(),
                                   derive=self._settings_from, apply=self._apply_settings)
        settings = self.params.derived
        queue_size = int(self.params['queue_size'])
        motions_file = self.params['motions_file'] or None
        cache_dir = self.params['plan_cache_dir']
        self._planner = Planner(settings, motions_file,
                                plan_cache=PlanCache(cache_dir) if cache_dir else None)
        self._publisher = self.create_publisher(MotionPlan, MOTION_PLAN, latched_qos())
        self._service = self.create_service(PlanMotion, PLAN_MOTION_SERVICE, self._on_request,
                                            callback_group=ReentrantCallbackGroup())
        self._publish_group = MutuallyExclusiveCallbackGroup()
        self._queue = queue.Queue(maxsize=queue_size)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, name='planner_solver', daemon=True)
        self._worker.start()
        prebuild = [m for m in self.params['prebuild'] if m]
        if self.params['warm_up'] or prebuild:
            threading.Thread(target=self._start_up, args=(bool(self.params['warm_up']), prebuild),
                             name='planner_start_up', daemon=True).start()
        self.get_logger().info(f'planner ready: motions {", ".join(self._planner.library.names())}')

    # ---- parameters ------------------------------------------------------------------------

    @staticmethod
    def _settings_from(values):
        settings = {name: values[name] for name in PlannerSettings.scalar_names()}
        settings['weights'] = {name: float(values[f'weights.{name}']) for name in DEFAULT_WEIGHTS}
        for name in PlannerSettings.scalar_names():
            if name not in _INT_SETTINGS:
                settings[name] = float(settings[name])
        return PlannerSettings(**settings)

    def _apply_settings(self, settings, values, changed):
        self._planner.settings = settings

    # ---- requests --------------------------------------------------------------------------

    def _refuse(self, response, message):
        response.success = False
        response.message = message
        return response

    def _on_request(self, request, response):
        values = list(request.parameter_values)
        if any(not math.isfinite(v) for v in values):
            return self._refuse(response, 'parameter_values contains NaN or inf: '
                                f'{values}')
        try:
            task, mode = self._planner.validate(request.motion, request.mode,
                                                request.parameter_names, values,
                                                request.time_limit_s)
            start = measured_start(request)
            if start is not None:
                task = replace(task, start_configuration=self._planner.start_configuration(
                    task, *start))
        except ValueError as error:
            return self._refuse(response, f'invalid request: {error}')
        if request.use_cache:
            cached = self._planner.cached(task, mode)
            if cached is not None:
                return self._answer(response, cached, 'served from cache')
        job = _Job(task=task, mode=mode, request=request, start=start)
        try:
            self._queue.put_nowait(job)
        except queue.Full:
            return self._refuse(response, f'planner busy: {self._queue.maxsize} requests are '
                                'already waiting for the solver; retry later')
        job.done.wait()
        if job.error:
            return self._refuse(response, job.error)
        return self._answer(response, job.plan, '')

    def _answer(self, response, plan, note):
        stats = plan.stats
        response.plan = plan_to_msg(plan, self.get_clock().now().to_msg())
        response.success = bool(stats.success)
        if stats.success:
            response.message = (f'{plan.motion} ({plan.mode}) planned in '
                                f'{stats.solve_time_s:.2f} s, {stats.iterations} iterations, '
                                f'max torque ratio {stats.max_torque_ratio:.3f}'
                                + (f'; {note}' if note else ''))
            if not stats.from_cache:
                self._publisher.publish(response.plan)
        else:
            response.message = (f'solve failed: IPOPT status {stats.solver_status} after '
                                f'{stats.solve_time_s:.2f} s, {stats.iterations} iterations')
        return response

    def _work(self):
        while not self._stop.is_set():
            try:
                job = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            req = job.request
            try:
                job.plan = self._planner.plan(req.motion, job.mode, list(req.parameter_names),
                                              list(req.parameter_values), req.time_limit_s,
                                              use_cache=req.use_cache, start=job.start)
            except Exception as error:  # noqa: BLE001 - the answer must say what went wrong
                job.error = f'planner error: {type(error).__name__}: {error}'
                self.get_logger().error(job.error)
            finally:
                job.done.set()

    def _start_up(self, warm_up, motions):
        # Under the planner's lock: a request that needs a solve waits for it (a cached plan
        # is answered at once), and its own build is then only its NLP's. In the idle
        # scheduling class (this thread only, Linux): it runs on CPU time the graph leaves.
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_IDLE, os.sched_param(0))
        except (AttributeError, OSError) as error:
            self.get_logger().warning(f'start-up at normal priority ({error})')
        if warm_up:
            try:
                with self._planner._lock:
                    seconds = self._planner.warm_up()
                self.get_logger().info(f'warmed up the model and derivative blocks in '
                                       f'{seconds:.1f} s')
            except Exception as error:  # noqa: BLE001 - a request builds what it needs
                self.get_logger().error(f'warm-up failed ({type(error).__name__}: {error}); '
                                        'each request builds what it needs')
        for motion in motions:
            for mode in ('aakd', 'kd'):
                try:
                    task, _ = self._planner.validate(motion, mode)
                    with self._planner._lock:
                        self._planner.problem(task, mode, self._planner.settings.time_limit_s)
                    self.get_logger().info(f'compiled {motion} ({mode})')
                except ValueError as error:
                    self.get_logger().error(f'prebuild {motion}: {error}')

    def destroy_node(self):
        self._stop.set()
        return super().destroy_node()


def main(args=None):
    """Console entry: planner_node --ros-args --params-file config/planner.yaml."""
    rclpy.init(args=args)
    node = None
    try:
        node = PlannerNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    main()
