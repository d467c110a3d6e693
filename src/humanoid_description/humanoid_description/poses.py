"""Named initial poses: joint angles and the base height that puts the soles on the surface."""
import numpy as np

from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS, joint_index

# Leg flexion of each pose (rad): hip pitch -a, knee 2a, ankle -a keeps the sole level.
# 'stand' is the nominal stance of every motion (knees bent as the robot's usual stance);
# 'crouch' is a deeper stance used for tests of the PD stand.
POSE_LEG_FLEXION = {'stand': 0.55, 'crouch': 0.8}
# Arms slightly forward and out, elbows bent: clear of the torso and the thighs.
ARM_POSTURE = {'shoulder_pitch': 0.0, 'shoulder_abad': 0.15, 'elbow': -0.6}


def pose_joint_positions(pose='stand'):
    """(NUM_JOINTS,) joint angles of a named pose."""
    if pose not in POSE_LEG_FLEXION:
        raise ValueError(f'unknown pose {pose!r}; poses are {tuple(POSE_LEG_FLEXION)}')
    a = POSE_LEG_FLEXION[pose]
    q = np.zeros(NUM_JOINTS)
    for side in ('left', 'right'):
        q[joint_index(f'{side}_hip_pitch')] = -a
        q[joint_index(f'{side}_knee')] = 2.0 * a
        q[joint_index(f'{side}_ankle')] = -a
        for joint, value in ARM_POSTURE.items():
            q[joint_index(f'{side}_{joint}')] = value
    return q


def base_height_on_surface(model, joint_positions, surface_height=0.0):
    """Base z (m) that puts the lowest contact point of an upright robot on the surface."""
    import pinocchio as pin
    data = model.createData()
    q = pin.neutral(model)
    q[7:] = joint_positions
    pin.framesForwardKinematics(model, data, q)
    from humanoid_description.joints import CONTACT_NAMES
    lowest = min(data.oMf[model.getFrameId(name)].translation[2] for name in CONTACT_NAMES)
    return surface_height - lowest


def stand_com_height(model):
    """CoM height (m) over the soles of the upright robot in the nominal 'stand' pose."""
    import pinocchio as pin
    data = model.createData()
    q = pin.neutral(model)
    q[7:] = pose_joint_positions('stand')
    q[2] = base_height_on_surface(model, q[7:])
    return float(pin.centerOfMass(model, data, q)[2])


__all__ = ['JOINT_NAMES', 'pose_joint_positions', 'base_height_on_surface', 'stand_com_height']
