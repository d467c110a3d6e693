"""Joint and contact naming of the MIT Humanoid: the one order used everywhere.

The paper (Fig. 2) gives 5-DoF legs and 3-DoF arms: 2 x 5 + 2 x 3 = 16 actuated
joints. (The design notes say 18; their own joint list also sums to 16.)

Joint order, the order of every joint array in messages, libraries and configs:

    0 left_hip_yaw     5 left_shoulder_pitch     8 right_hip_yaw    13 right_shoulder_pitch
    1 left_hip_abad    6 left_shoulder_abad      9 right_hip_abad   14 right_shoulder_abad
    2 left_hip_pitch   7 left_elbow             10 right_hip_pitch  15 right_elbow
    3 left_knee                                 11 right_knee
    4 left_ankle                                12 right_ankle

It is the depth-first order in which Pinocchio (child links sorted by name) and MuJoCo (file
order) both walk the URDF, so model arrays need no re-indexing; model.load_pinocchio_model
checks it.

Contact order (four point contacts, the order of every contact array):

    0 left_toe   1 left_heel   2 right_toe   3 right_heel
"""

SIDES = ('left', 'right')
LEG_JOINTS = ('hip_yaw', 'hip_abad', 'hip_pitch', 'knee', 'ankle')
ARM_JOINTS = ('shoulder_pitch', 'shoulder_abad', 'elbow')

JOINT_NAMES = tuple(f'{side}_{j}' for side in SIDES for j in LEG_JOINTS + ARM_JOINTS)
NUM_JOINTS = len(JOINT_NAMES)

CONTACT_NAMES = ('left_toe', 'left_heel', 'right_toe', 'right_heel')
NUM_CONTACTS = len(CONTACT_NAMES)

FOOT_LINKS = ('left_foot', 'right_foot')
BASE_LINK = 'base'


def joint_index(name):
    """Index of a joint in the one joint order; ValueError for an unknown name."""
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise ValueError(f'unknown joint {name!r}; joints are {JOINT_NAMES}') from None


def leg_joint_indices(side):
    """Indices of the five joints of the 'left' or 'right' leg, hip yaw to ankle."""
    if side not in SIDES:
        raise ValueError(f'side must be one of {SIDES}, not {side!r}')
    return tuple(joint_index(f'{side}_{j}') for j in LEG_JOINTS)


def arm_joint_indices(side):
    """Indices of the three joints of the 'left' or 'right' arm."""
    if side not in SIDES:
        raise ValueError(f'side must be one of {SIDES}, not {side!r}')
    return tuple(joint_index(f'{side}_{j}') for j in ARM_JOINTS)
