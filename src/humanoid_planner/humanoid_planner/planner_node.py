"""The /plan_motion service node: a thin shell around humanoid_planner.planner.Planner.

* Parameters: every tunable of PlannerSettings (+ weights.<block>, motions_file, queue_size,
  prebuild, plan_cache_dir), loaded from config/planner.yaml (``--ros-args --params-file``),
  checked by an on-set callback (a bad value is refused with the reason).
* Requests: validated at once in the service callback (unknown motion or mode, parameter out of
  range, names/values of different lengths, NaN, bad time limit): ``success: false`` and the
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
import queue
import threading
from dataclasses import dataclass, field

import rclpy
from humanoid_description.graph import MOTION_PLAN, PLAN_MOTION_SERVICE, latched_qos
from humanoid_msgs.msg import MotionPlan
from humanoid_msgs.srv import PlanMotion
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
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
    done: threading.Event = field(default_factory=threading.Event)
    plan: object = None
    error: str = ''


class PlannerNode(Node):
    """Serves /plan_motion and publishes /motion_plan."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        defaults = PlannerSettings()
        for name in PlannerSettings.scalar_names():
            low, high = PlannerSettings.RANGES[name]
            self.declare_parameter(name, getattr(defaults, name), ParameterDescriptor(
                description=f'planner setting, range [{low}, {high}]'))
        for name, value in DEFAULT_WEIGHTS.items():
            self.declare_parameter(f'weights.{name}', float(value), ParameterDescriptor(
                description='eq. (8) weight of this block of X_k, >= 0'))
        self.declare_parameter('motions_file', '')
        self.declare_parameter('queue_size', 4, ParameterDescriptor(
            description='requests waiting for the solver; more are refused (1-100)'))
        self.declare_parameter('prebuild', [''], ParameterDescriptor(
            description='motions whose NLPs are compiled at start'))
        self.declare_parameter('plan_cache_dir', '', ParameterDescriptor(
            description="folder of plans kept between runs ('' = none; read at start)"))
        settings = self._settings_from(self._current_values())
        queue_size = int(self.get_parameter('queue_size').value)
        if not 1 <= queue_size <= 100:
            raise ValueError(f'queue_size = {queue_size} outside [1, 100]')
        motions_file = self.get_parameter('motions_file').value or None
        cache_dir = self.get_parameter('plan_cache_dir').value
        self._planner = Planner(settings, motions_file,
                                plan_cache=PlanCache(cache_dir) if cache_dir else None)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._publisher = self.create_publisher(MotionPlan, MOTION_PLAN, latched_qos())
        self._service = self.create_service(PlanMotion, PLAN_MOTION_SERVICE, self._on_request,
                                            callback_group=ReentrantCallbackGroup())
        self._publish_group = MutuallyExclusiveCallbackGroup()
        self._queue = queue.Queue(maxsize=queue_size)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, name='planner_solver', daemon=True)
        self._worker.start()
        prebuild = [m for m in self.get_parameter('prebuild').value if m]
        if prebuild:
            threading.Thread(target=self._prebuild, args=(prebuild,), daemon=True).start()
        self.get_logger().info(f'planner ready: motions {", ".join(self._planner.library.names())}')

    # ---- parameters ------------------------------------------------------------------------

    def _current_values(self):
        values = {name: self.get_parameter(name).value
                  for name in PlannerSettings.scalar_names()}
        values['weights'] = {name: self.get_parameter(f'weights.{name}').value
                             for name in DEFAULT_WEIGHTS}
        return values

    @staticmethod
    def _settings_from(values):
        values = dict(values)
        for name in _INT_SETTINGS:
            value = values[name]
            if isinstance(value, float) and value.is_integer():
                values[name] = int(value)
            if not isinstance(values[name], int) or isinstance(values[name], bool):
                raise ValueError(f'{name} must be an integer, got {value!r}')
        for name, value in values.items():
            if name not in _INT_SETTINGS and name != 'weights':
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f'{name} must be a number, got {value!r}')
                values[name] = float(value)
        values['weights'] = {k: float(v) for k, v in values['weights'].items()}
        return PlannerSettings(**values)

    def _on_set_parameters(self, parameters):
        values = self._current_values()
        for param in parameters:
            name = param.name
            if name.startswith('weights.') and name[8:] in DEFAULT_WEIGHTS:
                if not isinstance(param.value, (int, float)) or isinstance(param.value, bool):
                    return SetParametersResult(successful=False,
                                               reason=f'{name} must be a number')
                values['weights'][name[8:]] = param.value
            elif name in values:
                values[name] = param.value
            elif name in ('motions_file', 'prebuild', 'queue_size', 'plan_cache_dir'):
                return SetParametersResult(successful=False,
                                           reason=f'{name} is read at start-up only')
        try:
            settings = self._settings_from(values)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._planner.settings = settings
        return SetParametersResult(successful=True)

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
        except ValueError as error:
            return self._refuse(response, f'invalid request: {error}')
        if request.use_cache:
            cached = self._planner.cached(task, mode)
            if cached is not None:
                return self._answer(response, cached, 'served from cache')
        job = _Job(task=task, mode=mode, request=request)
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
                                              use_cache=req.use_cache)
            except Exception as error:  # noqa: BLE001 - the answer must say what went wrong
                job.error = f'planner error: {type(error).__name__}: {error}'
                self.get_logger().error(job.error)
            finally:
                job.done.set()

    def _prebuild(self, motions):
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
