"""The flight corrections: the motion library names them per motion, the plan and its message
carry them, and the WBIC reads them from the plan (its config has no motion lists)."""
import numpy as np
import pytest
import yaml

from humanoid_planner.conversion import plan_to_msg
from humanoid_planner.motions import FLIGHT_CORRECTIONS, MotionLibrary, default_motions_path
from humanoid_planner.plan import MotionPlan, PlanStats
from humanoid_wbic import references
from humanoid_wbic.messages import plan_from_msg


def test_the_library_and_the_wbic_name_the_same_corrections():
    assert FLIGHT_CORRECTIONS == references.FLIGHT_CORRECTIONS
    assert (references.TURN_SYNC, references.TOUCHDOWN_TIMING,
            references.LANDING_HIP_OFFSET) == FLIGHT_CORRECTIONS


def test_the_default_motions_use_the_corrections_the_wbic_applied_to_them():
    """The same corrections for the same motions as the WBIC's former motion lists: the turn
    sync for the full turns, the touchdown timing for the flat back flip, the hip offset for
    the platform's; none for the spin and the jumps."""
    library = MotionLibrary.from_yaml()
    expected = {'backflip': ('turn_sync', 'touchdown_timing'),
                'frontflip': ('turn_sync',),
                'platform_backflip': ('turn_sync', 'landing_hip_offset')}
    assert set(library.names()) >= set(expected)
    for name in library.names():
        assert library.spec(name).flight_corrections == expected.get(name, ()), name
        assert library.task(name).flight_corrections == expected.get(name, ()), name


def test_the_library_refuses_unknown_or_repeated_corrections():
    with open(default_motions_path(), encoding='utf-8') as stream:
        raw = yaml.safe_load(stream)
    motion = next(iter(raw['motions']))
    for bad in (['somersault_fix'], ['turn_sync', 'turn_sync'], 'turn_sync', [1]):
        raw['motions'][motion]['flight_corrections'] = bad
        with pytest.raises(ValueError, match=f'motions.{motion}.flight_corrections'):
            MotionLibrary(raw)
    raw['motions'][motion]['flight_corrections'] = []
    assert MotionLibrary(raw).spec(motion).flight_corrections == ()


def tiny_plan(corrections):
    """A three-knot MotionPlan (standing still) carrying corrections."""
    n = 3
    zeros3, zeros16 = np.zeros((n, 3)), np.zeros((n, 16))
    return MotionPlan(
        motion='test_motion', mode='aakd', parameters={}, scene='flat', scene_height=0.0,
        dt=0.1, orientation_sequence='yxz', time=np.arange(n) * 0.1, base_position=zeros3,
        base_orientation=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), base_angles=zeros3,
        base_linear_velocity=zeros3, base_angular_velocity=zeros3, joint_position=zeros16,
        joint_velocity=zeros16, com_position=zeros3, com_velocity=zeros3,
        com_acceleration=zeros3, cam=zeros3, cam_rate=zeros3,
        contact_position=np.zeros((n, 4, 3)), contact_force=np.zeros((n, 4, 3)),
        in_contact=np.ones((n, 4), bool), liftoff_time=0.1, touchdown_time=0.2,
        flight_joint_position=np.zeros(16), landing_joint_position=np.zeros(16),
        landing_base_orientation=np.array([0.0, 0.0, 0.0, 1.0]),
        landing_com_position=np.zeros(3), target_rotation=0.0,
        target_axis=np.array([0.0, 1.0, 0.0]), exact_joint_torque=zeros16,
        stats=PlanStats(True, 'Solve_Succeeded', 0.0, 0), flight_corrections=corrections)


@pytest.mark.parametrize('corrections', [(), ('turn_sync',), ('turn_sync', 'touchdown_timing'),
                                         ('turn_sync', 'landing_hip_offset')])
def test_the_plan_message_carries_the_corrections_to_the_wbic(corrections):
    msg = plan_to_msg(tiny_plan(corrections))
    assert tuple(msg.flight_corrections) == corrections
    assert plan_from_msg(msg).flight_corrections == corrections


def test_the_wbic_refuses_a_plan_with_a_correction_it_does_not_know():
    msg = plan_to_msg(tiny_plan(('turn_sync', 'somersault_fix')))
    with pytest.raises(ValueError, match='somersault_fix'):
        plan_from_msg(msg)
