"""The contact-phase state machine on scripted contact sequences (500 Hz ticks of sim time)."""
import math

import pytest

from humanoid_executive import phase_machine as pm

DT = 0.002
OPEN = (False, False, False, False)
FULL = (True, True, True, True)


class Script:
    """Feeds a PhaseMachine one tick at a time, like the node's RobotState callback."""

    def __init__(self, config=None):
        self.machine = pm.PhaseMachine(config or pm.PhaseMachineConfig())
        self.t = 0.0
        self.mpc_time = None
        self.transitions = []

    def tick(self, n=1, mpc=False, **fields):
        for _ in range(n):
            self.t = round(self.t + DT, 9)
            if mpc:
                self.mpc_time = self.t
            inputs = pm.PhaseInputs(time=self.t, state_time=self.t, mpc_time=self.mpc_time,
                                    **fields)
            transition = self.machine.step(inputs)
            if transition:
                self.transitions.append(transition)
        return self.machine.phase

    def execute(self, liftoff=0.4, touchdown=0.8):
        transition, reason = self.machine.execute('backflip', liftoff, touchdown, self.t)
        assert transition is not None, reason
        self.transitions.append(transition)


def walk_to_landing(script):
    script.execute()
    script.tick(175, contacts=FULL, normal_forces=(60.0,) * 4)     # 0.35 s of push-off
    assert script.machine.phase == pm.TAKEOFF
    # 48 ms before the planned lift-off: confirmed once open for liftoff_confirm_s (6 ticks).
    script.tick(6, contacts=OPEN, normal_forces=(0.0,) * 4, base_height=0.7)
    assert script.machine.phase == pm.FLIGHT
    script.tick(145, contacts=OPEN, base_height=0.9, torso_up_z=-1.0)   # upside down is fine
    assert script.machine.phase == pm.FLIGHT
    script.tick(1, contacts=FULL, linear_speed=2.0, angular_speed=3.0, base_height=0.55)
    assert script.machine.phase == pm.LANDING


def test_full_motion_stand_takeoff_flight_landing_stand():
    script = Script()
    assert script.tick(5) == pm.STAND
    walk_to_landing(script)
    script.tick(100, mpc=True, contacts=FULL, linear_speed=0.5, angular_speed=1.0)
    assert script.machine.phase == pm.LANDING
    script.tick(250, mpc=True, contacts=FULL, linear_speed=0.02)   # 250 samples span 0.498 s
    assert script.machine.phase == pm.LANDING
    script.tick(1, mpc=True, contacts=FULL, linear_speed=0.02)
    assert script.machine.phase == pm.STAND
    names = [t.name for t in script.transitions]
    assert names == ['TAKEOFF', 'FLIGHT', 'LANDING', 'STAND']
    assert [t.cause for t in script.transitions][1:3] == ['all four contact sensors open',
                                                          'full contact']
    motion = script.machine.motion
    assert motion.outcome == pm.STOOD
    assert motion.liftoff_at < motion.touchdown_at < motion.settle_at


def test_sensors_opening_early_in_the_crouch_are_not_a_liftoff():
    script = Script()
    script.execute(liftoff=0.4)
    script.tick(10, contacts=FULL, normal_forces=(60.0,) * 4)
    script.tick(20, contacts=OPEN, normal_forces=(3.0,) * 4)       # unloaded feet at 0.02 s
    assert script.machine.phase == pm.TAKEOFF
    script.tick(150, contacts=FULL, normal_forces=(150.0,) * 4)
    script.tick(6, contacts=OPEN, normal_forces=(0.0,) * 4)        # from 0.362 s: lift-off
    assert script.machine.phase == pm.FLIGHT
    assert script.machine.motion.liftoff_at == pytest.approx(0.362)


def test_a_bounce_in_the_last_push_is_not_a_liftoff():
    script = Script()
    script.execute(liftoff=0.4)
    script.tick(190, contacts=FULL, normal_forces=(150.0,) * 4)    # to 0.38 s
    script.tick(4, contacts=OPEN, normal_forces=(0.0,) * 4)        # 8 ms off the ground
    assert script.machine.phase == pm.TAKEOFF
    script.tick(3, contacts=FULL, normal_forces=(40.0,) * 4)       # back down, still pushing
    script.tick(2, contacts=OPEN, normal_forces=(0.0,) * 4)        # off again at 0.396 s
    assert script.machine.phase == pm.TAKEOFF
    script.tick(1, contacts=OPEN, normal_forces=(0.0,) * 4)        # 0.4 s: the plan's
    assert script.machine.phase == pm.FLIGHT                       # lift-off: no more wait
    assert script.machine.motion.liftoff_at == pytest.approx(0.396)
    assert script.machine.phase_start == pytest.approx(0.396)


def test_sensors_open_since_the_crouch_do_not_date_the_flight_into_it():
    script = Script()
    script.execute(liftoff=0.4)
    script.tick(100, contacts=FULL, normal_forces=(150.0,) * 4)    # to 0.2 s
    script.tick(54, contacts=OPEN, normal_forces=(0.0,) * 4)       # open from 0.202 s
    assert script.machine.phase == pm.TAKEOFF                      # 0.308 s; window 0.3 s
    script.tick(1, contacts=OPEN, normal_forces=(0.0,) * 4)
    assert script.machine.phase == pm.FLIGHT                       # 10 ms into the window
    assert script.machine.motion.liftoff_at == pytest.approx(0.3)


def test_open_sensors_after_the_planned_liftoff_switch_at_once():
    script = Script()
    script.execute(liftoff=0.1)
    script.tick(50, contacts=FULL, normal_forces=(150.0,) * 4)     # to 0.1 s
    script.tick(1, contacts=OPEN, normal_forces=(0.0,) * 4)
    assert script.machine.phase == pm.FLIGHT
    assert script.machine.motion.liftoff_at == pytest.approx(0.102)


def test_flight_when_liftoff_time_passes_without_contact_force():
    script = Script()
    script.execute(liftoff=0.1)
    script.tick(49, contacts=(True, False, False, False), normal_forces=(50.0, 0, 0, 0))
    assert script.machine.phase == pm.TAKEOFF          # before the lift-off time
    script.tick(1, contacts=(True, False, False, False), normal_forces=(2.0, 0, 0, 0))
    assert script.machine.phase == pm.FLIGHT             # a sensor stuck closed, no force
    assert 'lift-off time passed' in script.machine.cause


def test_contacts_early_in_the_flight_are_not_a_touchdown():
    script = Script()
    script.execute(liftoff=0.05, touchdown=0.45)          # 0.4 s of planned flight
    script.tick(6, contacts=OPEN)
    assert script.machine.phase == pm.FLIGHT
    script.tick(20, contacts=(True,) * 4)                 # a foot dragging off the ground
    assert script.machine.phase == pm.FLIGHT
    script.tick(80, contacts=OPEN)                        # past half the planned flight
    script.tick(1, contacts=(True,) * 4)
    assert script.machine.phase == pm.LANDING


def test_partial_touchdown_after_timeout():
    script = Script(pm.PhaseMachineConfig(landing_partial_s=0.02))
    script.execute(liftoff=0.05)
    script.tick(200, contacts=OPEN)                       # past half the planned flight
    two = (True, False, True, False)                      # toes down, heels late
    script.tick(10, contacts=two)                         # 10 samples span 18 ms
    assert script.machine.phase == pm.FLIGHT
    script.tick(1, contacts=two)
    assert script.machine.phase == pm.LANDING
    assert script.machine.cause.startswith('2 contacts')


def test_chattering_contacts_land_once_two_points_have_touched():
    # On impact a back flip's toes closed and opened every few ms: no two sensors were closed
    # together for 20 ms, yet the feet were on the ground.
    script = Script(pm.PhaseMachineConfig(landing_partial_s=0.02))
    script.execute(liftoff=0.05)
    script.tick(200, contacts=OPEN)                       # past half the planned flight
    first_touch = script.t + DT
    left_toe, right_toe = (True, False, False, False), (False, False, True, False)
    for _ in range(5):                                    # 20 ms of alternating toes
        script.tick(1, contacts=left_toe)
        script.tick(1, contacts=right_toe)
    assert script.machine.phase == pm.FLIGHT              # 18 ms after the first touch
    script.tick(1, contacts=OPEN)
    assert script.machine.phase == pm.LANDING
    assert script.machine.phase_start == pytest.approx(first_touch + 0.02)
    assert script.machine.cause.startswith('2 contacts touched')


def test_single_contact_does_not_land():
    script = Script()
    script.execute(liftoff=0.05)
    script.tick(6, contacts=OPEN)
    script.tick(50, contacts=(True, False, False, False))
    assert script.machine.phase == pm.FLIGHT


def test_no_touchdown_goes_to_damping():
    script = Script()
    script.execute(liftoff=0.05, touchdown=0.5)
    script.tick(6, contacts=OPEN)
    script.tick(500, contacts=OPEN)
    assert script.machine.phase == pm.DAMPING
    assert 'no touchdown' in script.machine.cause
    assert script.machine.motion.outcome == pm.OUT_DAMPING


def test_landing_without_mpc_goes_to_damping():
    script = Script()
    walk_to_landing(script)
    script.tick(125, contacts=FULL, linear_speed=1.0)     # 0.25 s: still inside the grace
    assert script.machine.phase == pm.LANDING
    script.tick(1, contacts=FULL, linear_speed=1.0)
    assert script.machine.phase == pm.DAMPING
    assert 'no MPC solution' in script.machine.cause


def test_dead_mpc_during_landing_goes_to_damping():
    script = Script()
    walk_to_landing(script)
    script.tick(100, mpc=True, contacts=FULL, linear_speed=1.0)
    script.tick(126, contacts=FULL, linear_speed=1.0)      # solutions stop
    assert script.machine.phase == pm.DAMPING


@pytest.mark.parametrize('fields,cause', [
    (dict(non_foot_contact=True, non_foot_bodies=('base',)), 'non-foot contact (base)'),
    (dict(torso_up_z=math.cos(1.2)), 'torso tilted'),
    (dict(base_height=0.2), 'torso down'),
])
def test_fallen_in_landing(fields, cause):
    script = Script()
    walk_to_landing(script)
    script.tick(1, mpc=True, contacts=FULL, **fields)
    assert script.machine.phase == pm.FALLEN
    assert script.machine.cause.startswith(cause)
    assert script.machine.motion.outcome == pm.OUT_FALLEN
    assert script.tick(10, mpc=True) == pm.FALLEN           # terminal until reset
    assert script.machine.reset(script.t).name == 'STAND'


def test_fallen_in_stand_and_non_foot_contact_in_flight():
    script = Script()
    script.tick(1, torso_up_z=0.0)
    assert script.machine.phase == pm.FALLEN
    script = Script()
    script.execute()
    script.tick(1, contacts=OPEN)
    script.tick(1, contacts=OPEN, non_foot_contact=True, non_foot_bodies=('left_lower_arm',))
    assert script.machine.phase == pm.FALLEN


def test_stale_and_non_finite_state_go_to_damping():
    script = Script()
    script.tick(1)
    transition = script.machine.step(pm.PhaseInputs(time=script.t + 0.021,
                                                    state_time=script.t))
    assert transition.name == 'DAMPING' and transition.cause.startswith('stale robot state')
    script = Script()
    script.tick(1, linear_speed=float('nan'))
    assert script.machine.phase == pm.DAMPING
    assert script.machine.cause == 'non-finite robot state'
    script = Script()
    assert script.machine.step(pm.PhaseInputs(time=0.1)).cause == 'no robot state'


def test_cancel_in_takeoff_and_in_flight():
    script = Script()
    script.execute()
    script.tick(10)
    assert script.machine.cancel(script.t).name == 'STAND'
    assert script.machine.motion.outcome == pm.CANCELED
    script = Script()
    script.execute(liftoff=0.05)
    script.tick(6, contacts=OPEN)
    assert script.machine.cancel(script.t) is None            # in the air: land first
    script.tick(200, contacts=OPEN)
    script.tick(1, contacts=FULL)
    script.tick(260, mpc=True, contacts=FULL)
    assert script.machine.phase == pm.STAND
    assert script.machine.motion.outcome == pm.CANCELED


def test_liftoff_that_never_happens_aborts_to_stand():
    script = Script()
    script.execute(liftoff=0.2)
    script.tick(200, contacts=FULL, normal_forces=(50.0,) * 4)
    assert script.machine.phase == pm.STAND
    assert script.machine.motion.outcome == pm.ABORTED


def test_execute_refusals_and_external_failure():
    script = Script()
    assert script.machine.execute('x', float('nan'), 1.0, 0.0)[0] is None
    script.execute()
    transition, reason = script.machine.execute('again', 0.4, 0.8, script.t)
    assert transition is None and 'TAKEOFF' in reason
    assert script.machine.fail('plan lost', script.t).name == 'DAMPING'
    assert script.machine.motion.message == 'plan lost'
    with pytest.raises(ValueError):
        pm.PhaseMachineConfig(stale_state_s=0.0)


def test_standing_still_needs_settle_time_at_rest():
    machine = pm.PhaseMachine()
    settle = machine.config.settle_time_s
    assert not machine.standing_still(0.0)
    # Moving (settling onto the feet after the start): not still, however long.
    for k in range(100):
        machine.step(pm.PhaseInputs(time=0.002 * k, state_time=0.002 * k, linear_speed=0.2))
    assert not machine.standing_still(0.2)
    t0 = 0.2
    for k in range(int(settle / 0.002) + 2):
        t = t0 + 0.002 * k
        machine.step(pm.PhaseInputs(time=t, state_time=t))
    assert machine.standing_still(t)
    # One foot off: the count restarts.
    machine.step(pm.PhaseInputs(time=t + 0.002, state_time=t + 0.002,
                                contacts=(True, True, False, True)))
    assert not machine.standing_still(t + 0.002)
