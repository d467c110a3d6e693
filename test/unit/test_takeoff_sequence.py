"""The execution order from a goal's plan to TAKEOFF (humanoid_executive.takeoff_sequence), the
one the phase manager node and scripts/dev/closed_loop.py both step: stand still, place and
publish the plan, every consumer's receipt, TAKEOFF ahead; and each refusal with its reason."""
import types

import pytest
from humanoid_msgs.msg import RobotState

from humanoid_executive import phase_machine as pm
from humanoid_executive import takeoff_sequence as ts
from humanoid_executive.messages import phase_inputs_from_msg
from humanoid_executive.plan_frame import StartLimits

TICK = 0.002
TIMES = ts.SequenceTimes(stand_still_s=0.2, stand_still_wait_s=1.0, plan_ack_wait_s=0.5,
                         plan_republish_s=0.1, takeoff_lead_s=0.05)
LIMITS = StartLimits(linear_speed=0.1, angular_speed=0.3, tilt=0.15, surface_tolerance=0.025,
                     fixed_distance=0.02, fixed_yaw=0.05)
PLAN = types.SimpleNamespace(liftoff_time=0.4, touchdown_time=0.8)


def state_at(t, speed=0.0, contacts=(True, True, True, True)):
    msg = RobotState()
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))
    msg.base_pose.position.z = 0.6
    msg.base_pose.orientation.w = 1.0
    msg.base_twist.linear.x = float(speed)
    msg.foot_contact = list(contacts)
    msg.foot_normal_force = [50.0] * 4
    return msg


class Run:
    """A machine and a sequence stepped tick by tick on made-up states."""

    def __init__(self, place=None, times=TIMES, needs_replan=None):
        self.machine = pm.PhaseMachine()
        self.placed = []

        def default_place(state):
            self.placed.append(state)
            return PLAN, ''
        self.sequence = ts.TakeoffSequence(self.machine, 'forward_jump', times,
                                           place or default_place, 0.0, LIMITS,
                                           needs_replan=needs_replan)
        self.t = 0.0
        self.wall = 100.0
        self.steps = []

    def tick(self, receipt=lambda plan: (False, '', ['wbic_node', 'mpc_node']), speed=0.0,
             advance_clock=True, wall_step=TICK):
        state = state_at(self.t, speed)
        self.machine.step(phase_inputs_from_msg(state, self.t))
        step = self.sequence.advance(self.t, self.wall, state, receipt)
        self.steps.append((self.t, step))
        if advance_clock:
            self.t += TICK
        self.wall += wall_step
        return step

    def until(self, action, receipt=lambda plan: (False, '', ['wbic_node', 'mpc_node']),
              limit_s=5.0, passing=(ts.WAIT,), **kw):
        while self.t < limit_s:
            step = self.tick(receipt, **kw)
            if step.action == action:
                return step
            assert step.action in passing, step
        raise AssertionError(f'no {action} within {limit_s} s')


def test_the_plan_is_placed_after_stand_still_and_takeoff_follows_every_receipt():
    run = Run()
    for _ in range(20):
        run.tick(speed=0.5)               # settling: not still, the sequence waits
    assert run.steps[-1][1].action == ts.WAIT and not run.placed
    still_from = run.t
    publish = run.until(ts.PUBLISH)
    assert publish.plan is PLAN and not publish.reason
    assert run.steps[-1][0] == pytest.approx(still_from + TIMES.stand_still_s, abs=1.5 * TICK)
    assert run.sequence.stage == ts.RECEIPT and run.machine.phase == pm.STAND
    for _ in range(5):
        assert run.tick().action == ts.WAIT
    now = run.t
    takeoff = run.tick(receipt=lambda plan: (plan is PLAN, '', []))
    assert takeoff.action == ts.TAKEOFF and takeoff.plan is PLAN
    assert takeoff.transition.phase == pm.TAKEOFF
    assert takeoff.transition.time == pytest.approx(now + TIMES.takeoff_lead_s)
    assert run.machine.phase == pm.TAKEOFF and run.sequence.stage == ts.DONE
    with pytest.raises(RuntimeError, match='has ended'):
        run.sequence.advance(run.t, run.wall, state_at(run.t), lambda plan: (True, '', []))


def test_a_robot_that_does_not_stand_still_in_time_is_refused_with_what_moves():
    run = Run()
    step = run.until(ts.REFUSE, speed=0.5)
    assert step.outcome == pm.ABORTED
    assert 'did not stand still for 0.2 s within 1.0 s' in step.reason
    assert 'base speed 0.50 m/s' in step.reason
    assert run.t == pytest.approx(TIMES.stand_still_wait_s, abs=2 * TICK)
    assert run.machine.phase == pm.STAND and not run.placed


def test_a_sim_clock_that_stops_ends_the_wait_on_wall_time():
    run = Run()
    step = run.tick(speed=0.5, advance_clock=False, wall_step=1.0)
    while step.action == ts.WAIT and run.wall < 1000.0:
        wall = run.wall
        step = run.tick(speed=0.5, advance_clock=False, wall_step=1.0)
    assert step.outcome == pm.ABORTED and run.t == 0.0
    assert wall - 100.0 == pytest.approx(ts.STAND_STILL_WALL_LIMIT_S, abs=1.01)


def test_a_start_the_plan_cannot_make_is_refused():
    run = Run(place=lambda state: (None, 'cannot start here: the feet are +0.400 m off'))
    step = run.until(ts.REFUSE)
    assert step.outcome == pm.ABORTED and step.reason == (
        'refused: cannot start here: the feet are +0.400 m off')
    assert run.machine.phase == pm.STAND


def test_a_consumer_that_rejects_the_plan_fails_the_goal_in_stand():
    run = Run()
    run.until(ts.PUBLISH)
    step = run.tick(receipt=lambda plan: (False, 'mpc_node rejected the plan: 3 knots', []))
    assert step.outcome == pm.PLAN_FAILED and 'mpc_node rejected' in step.reason
    assert run.machine.phase == pm.STAND


def test_a_missing_receipt_republishes_then_fails_naming_who_did_not_answer():
    run = Run()
    run.until(ts.PUBLISH)
    published = run.steps[-1][0]
    again = run.until(ts.PUBLISH, receipt=lambda plan: (False, '', ['mpc_node']))
    assert again.plan is PLAN and 'no plan receipt from mpc_node after 0.10 s' in again.reason
    assert run.steps[-1][0] - published == pytest.approx(TIMES.plan_republish_s, abs=1.5 * TICK)
    step = run.until(ts.REFUSE, receipt=lambda plan: (False, '', ['mpc_node']),
                     passing=(ts.WAIT, ts.PUBLISH))
    assert step.outcome == pm.PLAN_FAILED
    assert step.reason == ('no acknowledgement of the plan on /plan_ack from mpc_node within '
                           '0.50 s of sim and wall time')
    assert run.steps[-1][0] - published == pytest.approx(TIMES.plan_ack_wait_s, abs=1.5 * TICK)
    times = [t for t, s in run.steps if s.action == ts.PUBLISH]
    assert len(times) >= 4
    assert all(b - a == pytest.approx(TIMES.plan_republish_s, abs=1.5 * TICK)
               for a, b in zip(times, times[1:]))


def test_a_sim_faster_than_real_time_still_waits_the_acks_wall_time():
    # DDS runs on the wall clock: with the sim at 4x real time, 0.5 s of sim time is 0.125 s
    # of wall time, too short for a consumer that has just matched the plan's publisher.
    run = Run()
    run.until(ts.PUBLISH)
    published_wall = run.wall
    step = run.until(ts.REFUSE, receipt=lambda plan: (False, '', ['mpc_node']),
                     passing=(ts.WAIT, ts.PUBLISH), wall_step=TICK / 4.0, limit_s=10.0)
    assert step.outcome == pm.PLAN_FAILED
    assert run.wall - published_wall == pytest.approx(TIMES.plan_ack_wait_s, abs=TICK)
    run = Run()
    run.until(ts.PUBLISH)
    for _ in range(int(1.0 / TICK)):     # 1 s of sim time, 0.25 s of wall time: still waiting
        assert run.tick(receipt=lambda plan: (False, '', ['mpc_node']),
                        wall_step=TICK / 4.0).action in (ts.WAIT, ts.PUBLISH)
    assert run.tick(receipt=lambda plan: (True, '', []), wall_step=TICK / 4.0).action == (
        ts.TAKEOFF)


def test_a_robot_pushed_while_the_consumers_take_the_plan_is_refused():
    run = Run()
    run.until(ts.PUBLISH)
    step = run.tick(receipt=lambda plan: (True, '', []), speed=0.5)
    assert step.outcome == pm.ABORTED
    assert step.reason.startswith('refused: the robot is not standing still: base speed 0.50')
    assert run.machine.phase == pm.STAND


def test_not_ready_names_the_phase_and_waits_for_a_robot_that_has_not_stood_yet():
    machine = pm.PhaseMachine()
    moving = state_at(1.0, speed=0.5)
    assert ts.not_ready(machine, None, False, 0.0, LIMITS) == ''
    assert ts.not_ready(machine, moving, False, 0.0, LIMITS) == ''
    assert 'base speed 0.50 m/s' in ts.not_ready(machine, moving, True, 0.0, LIMITS)
    assert ts.not_ready(machine, state_at(1.0), True, 0.0, LIMITS) == ''
    machine.fail('no state', 1.0)
    reason = ts.not_ready(machine, state_at(1.0), True, 0.0, LIMITS)
    assert reason == 'the phase manager is in DAMPING (no state); reset first'


def test_the_times_and_limits_come_from_the_phase_managers_yaml():
    from humanoid_description.parameters import yaml_parameters
    values = yaml_parameters('phase_manager.yaml', 'phase_manager_node')
    times = ts.SequenceTimes.from_values(values)
    assert times.stand_still_s == values['stand_still_s']
    assert times.takeoff_lead_s == values['takeoff_lead_s']
    limits = ts.start_limits(values)
    assert limits.tilt == values['start_tilt_limit_rad']
    assert limits.linear_speed == values['settle_linear_speed']


def test_a_stance_off_the_plans_is_planned_again_once_from_the_measured_state():
    replanned_plan = types.SimpleNamespace(liftoff_time=0.4, touchdown_time=0.8)
    asked = []

    def needs_replan(plan, state):
        asked.append(plan)
        return 'the feet stand 0.050 m off the plan\'s stance' if plan is PLAN else ''
    run = Run(needs_replan=needs_replan)
    step = run.until(ts.REPLAN)
    assert step.reason.startswith('the feet stand 0.050 m') and step.state is not None
    assert run.sequence.stage == ts.REPLANNING
    for _ in range(50):      # the plan is being made: nothing is published meanwhile
        assert run.tick().action == ts.WAIT
    placed = []
    run.sequence.replanned(lambda state: (placed.append(state) or replanned_plan, ''))
    publish = run.tick()
    assert publish.action == ts.PUBLISH and publish.plan is replanned_plan
    assert placed and asked == [PLAN]       # asked once: the new plan is not judged again
    takeoff = run.until(ts.TAKEOFF, receipt=lambda plan: (plan is replanned_plan, '', []))
    assert takeoff.plan is replanned_plan
    with pytest.raises(RuntimeError, match='replanned in DONE'):
        run.sequence.replanned(lambda state: (PLAN, ''))


def test_the_stance_offset_is_the_largest_contact_point_distance():
    from humanoid_executive.plan_frame import ContactKinematics
    from humanoid_description.poses import pose_joint_positions
    kinematics = ContactKinematics()
    state = state_at(1.0)
    state.base_pose.position.z = 0.6079
    state.joint_position = list(pose_joint_positions('stand'))
    points = kinematics.contact_points([0.0, 0.0, 0.6079], [0.0, 0.0, 0.0, 1.0],
                                       state.joint_position)
    plan = types.SimpleNamespace(knots=[types.SimpleNamespace(contact_position=[
        types.SimpleNamespace(x=p[0], y=p[1], z=p[2]) for p in points])])
    assert ts.stance_offset(plan, state, kinematics) == pytest.approx(0.0, abs=1e-12)
    plan.knots[0].contact_position[3].x += 0.03
    plan.knots[0].contact_position[1].y -= 0.01
    assert ts.stance_offset(plan, state, kinematics) == pytest.approx(0.03)
