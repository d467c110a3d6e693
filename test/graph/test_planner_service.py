"""The /plan_motion service from a separate process: refusals, one solve, the cache, /motion_plan.

The node runs as its own process group on its own ROS domain id (100 + pid % 50); the group is
killed in ``finally`` whatever happens.
"""

import contextlib
import os
import signal
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip('rclpy')
from graph_harness import domain_id_for  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
pytest.importorskip('humanoid_msgs')

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
PARAMS = os.path.join(ROOT, 'config', 'planner.yaml')
SOLVE_TIMEOUT_S = 400.0


def _start_node(domain_id, log_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    with open(log_path, 'w') as log:
        return subprocess.Popen(
            [sys.executable, '-m', 'humanoid_planner.planner_node', '--ros-args',
             '--params-file', PARAMS, '-p', 'use_sim_time:=false'],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _kill(process):
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=5.0)


def _call(executor, client, request, timeout):
    future = client.call_async(request)
    start = time.monotonic()
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.done(), f'no answer within {timeout} s'
    return future.result(), time.monotonic() - start


def _request(motion, names=(), values=(), mode='aakd', time_limit=0.0, use_cache=True):
    from humanoid_msgs.srv import PlanMotion
    req = PlanMotion.Request()
    req.motion = motion
    req.mode = mode
    req.parameter_names = list(names)
    req.parameter_values = [float(v) for v in values]
    req.time_limit_s = float(time_limit)
    req.use_cache = use_cache
    return req


def _from_stance(request, joints, z=0.6079, quat=(0.0, 0.0, 0.0, 1.0)):
    """The request planned from a measured stance: the base at (1, 2, z), these joints."""
    pose = request.start_base_pose
    pose.position.x, pose.position.y, pose.position.z = 1.0, 2.0, z
    o = pose.orientation
    o.x, o.y, o.z, o.w = quat
    request.start_joint_position = [float(v) for v in joints]
    return request


@pytest.mark.slow
def test_planner_service(tmp_path):
    from humanoid_description.graph import MOTION_PLAN, PLAN_MOTION_SERVICE, latched_qos
    from humanoid_msgs.msg import MotionPlan
    from humanoid_msgs.srv import PlanMotion
    domain_id = domain_id_for('planner_service')
    process = _start_node(domain_id, tmp_path / 'planner_node.log')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('planner_service_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(PlanMotion, PLAN_MOTION_SERVICE)
        assert client.wait_for_service(timeout_sec=60.0), 'planner node did not come up'
        refusals = [
            (_request('moonwalk'), 'unknown motion'),
            (_request('forward_jump', ['distance'], [0.9]), 'outside its range'),
            (_request('forward_jump', ['distance'], [float('nan')]), 'NaN'),
            (_request('forward_jump', ['distance', 'height'], [0.3]), 'same length'),
            (_request('forward_jump', mode='fast'), 'unknown mode'),
            (_request('forward_jump', time_limit=-1.0), 'time_limit_s'),
            (_from_stance(_request('vertical_jump'), [0.0] * 15), '15 values, 16 expected'),
            (_from_stance(_request('vertical_jump'), [float('nan')] * 16), 'not finite'),
            (_from_stance(_request('vertical_jump'), [0.0] * 16, quat=(0.0, 0.0, 0.0, 0.5)),
             'quaternion norm'),
        ]
        _call(executor, client, refusals[0][0], 5.0)  # warm-up of the discovery path
        for request, fragment in refusals:
            response, elapsed = _call(executor, client, request, 5.0)
            assert not response.success
            assert fragment in response.message, response.message
            assert elapsed < 0.1, f'refusal took {elapsed:.3f} s'
        received = []
        node.create_subscription(MotionPlan, MOTION_PLAN, received.append, latched_qos())
        # A solve that cannot finish in 0.2 s: IPOPT's status in the answer.
        response, _ = _call(executor, client, _request('vertical_jump', time_limit=0.2),
                            SOLVE_TIMEOUT_S)
        assert not response.success
        assert 'WallTime' in response.message or 'CpuTime' in response.message, \
            response.message
        # A solve, a second identical request queued behind it, and a refusal while it runs.
        first = client.call_async(_request('vertical_jump'))
        second = client.call_async(_request('vertical_jump'))
        executor.spin_once(timeout_sec=0.5)
        response, elapsed = _call(executor, client, refusals[0][0], 5.0)
        assert not response.success and elapsed < 0.1, f'refusal during a solve: {elapsed} s'
        assert not first.done()
        executor.spin_until_future_complete(first, timeout_sec=SOLVE_TIMEOUT_S)
        executor.spin_until_future_complete(second, timeout_sec=60.0)
        response = first.result()
        assert response.success, response.message
        assert second.done() and second.result().success
        assert second.result().plan.stats.from_cache
        plan = response.plan
        assert plan.motion == 'vertical_jump' and plan.mode == 'aakd'
        assert len(plan.knots) > 10 and plan.touchdown_time > plan.liftoff_time
        assert plan.stats.max_torque_ratio <= 1.0
        assert plan.stats.max_dynamics_residual < 1e-5
        assert not plan.stats.from_cache
        cached, elapsed = _call(executor, client, _request('vertical_jump'), 10.0)
        assert cached.success and cached.plan.stats.from_cache
        deadline = time.monotonic() + 10.0
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert received and received[-1].motion == 'vertical_jump'
        # From a measured stance (the stand pose, the right toe turned out 0.1 rad): a plan of
        # its own, starting at those joints, not the cached one.
        from humanoid_description.joints import JOINT_NAMES
        from humanoid_description.poses import pose_joint_positions
        joints = pose_joint_positions('stand')
        joints[JOINT_NAMES.index('right_hip_yaw')] = -0.1
        measured, _ = _call(executor, client, _from_stance(_request('vertical_jump'), joints),
                            SOLVE_TIMEOUT_S)
        assert measured.success, measured.message
        assert measured.plan.measured_start and not measured.plan.stats.from_cache
        assert list(measured.plan.knots[0].joint_position) == pytest.approx(joints, abs=1e-6)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        _kill(process)
