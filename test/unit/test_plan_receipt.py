"""The phase manager's plan receipt: a take-off starts only on a plan every consumer holds."""
from humanoid_description import graph
from humanoid_msgs.msg import MotionPlan, PlanKnot
from humanoid_executive.phase_manager_node import plan_identity, plan_receipt, stamp_key

CONSUMERS = ['wbic_node', 'mpc_node']


def make_plan(sec, motion='forward_jump', touchdown=0.8):
    plan = MotionPlan()
    plan.header.stamp.sec, plan.header.stamp.nanosec = sec, 5
    plan.motion, plan.mode, plan.dt = motion, 'aakd', 0.025
    plan.knots = [PlanKnot() for _ in range(3)]
    plan.liftoff_time, plan.touchdown_time = 0.45, touchdown
    plan.stats.solve_time_s, plan.stats.iterations = 12.5, 140
    return plan


def ack(node, plan, reason=''):
    return graph.plan_ack_message(node, plan, plan.header.stamp, reason)


def seen(*plans):
    return {stamp_key(p.header.stamp): plan_identity(p) for p in plans}


def test_held_only_once_every_consumer_acknowledged_the_plan():
    plan = make_plan(10)
    identities = seen(plan)
    assert plan_receipt({}, plan_identity(plan), identities, CONSUMERS) == (False, '')
    acks = {'wbic_node': ack('wbic_node', plan)}
    assert plan_receipt(acks, plan_identity(plan), identities, CONSUMERS) == (False, '')
    acks['mpc_node'] = ack('mpc_node', plan)
    assert plan_receipt(acks, plan_identity(plan), identities, CONSUMERS) == (True, '')
    # No consumers to wait for: held at once.
    assert plan_receipt({}, plan_identity(plan), identities, []) == (True, '')


def test_an_ack_of_an_earlier_plan_does_not_count():
    old, new = make_plan(10, touchdown=0.7), make_plan(20, touchdown=0.8)
    acks = {name: ack(name, old) for name in CONSUMERS}
    assert plan_receipt(acks, plan_identity(new), seen(old, new), CONSUMERS) == (False, '')
    # An ack of a plan never seen on /motion_plan (unknown stamp) does not count either.
    assert plan_receipt(acks, plan_identity(new), seen(new), CONSUMERS) == (False, '')


def test_the_planners_copy_of_the_same_plan_counts():
    # The planner publishes a fresh plan on wall time, the phase manager re-stamps it on sim
    # time: a consumer that got them in the other order holds the planner's copy.
    planner_copy, executed = make_plan(1765000000), make_plan(3)
    acks = {'wbic_node': ack('wbic_node', planner_copy), 'mpc_node': ack('mpc_node', executed)}
    identities = seen(planner_copy, executed)
    assert plan_receipt(acks, plan_identity(executed), identities, CONSUMERS) == (True, '')
    other_motion = make_plan(1765000000, motion='lateral_jump')
    acks['wbic_node'] = ack('wbic_node', other_motion)
    identities = seen(other_motion, executed)
    assert plan_receipt(acks, plan_identity(executed), identities, CONSUMERS) == (False, '')


def test_a_rejection_is_reported_with_its_reason():
    plan = make_plan(10)
    acks = {'wbic_node': ack('wbic_node', plan, 'malformed motion plan: 3 knots, 0 joints'),
            'mpc_node': ack('mpc_node', plan)}
    held, refusal = plan_receipt(acks, plan_identity(plan), seen(plan), CONSUMERS)
    assert not held
    assert refusal == 'wbic_node rejected the plan: malformed motion plan: 3 knots, 0 joints'
    assert acks['wbic_node'].accepted is False and acks['mpc_node'].accepted is True
