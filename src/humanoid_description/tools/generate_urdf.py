#!/usr/bin/env python3
"""Write urdf/mit_humanoid.urdf, the one robot description, from the public MIT Humanoid
geometry (docs/robot_model.md) rescaled to the paper's 21 kg mass split.

The URDF is committed; this script documents how its numbers were obtained and regenerates
it. Run: python3 tools/generate_urdf.py (from src/humanoid_description).

Mass split (paper, Sec. II-A): 75.6 % torso + shoulders + hips, 22.5 % legs, 1.9 % arms of
21 kg. The public description's links are grouped the same way (torso group = base, hip_yaw,
hip_abad, shoulder; legs = upper_leg, lower_leg, foot; arms = upper_arm, lower_arm) and each
group's masses and inertias are scaled by one factor, which keeps every link's CoM and the
geometry (inertia scales linearly with mass at fixed geometry).
"""
import os

TOTAL_MASS = 21.0
SPLIT = {'torso': 0.756, 'leg': 0.225, 'arm': 0.019}

# Public description (later revision): mass (kg), CoM xyz (left side), principal inertia.
LINKS = {
    'base': ('torso', 7.954, (0.0096, 0.0009, 0.1517), (0.1685, 0.1014, 0.0918)),
    'hip_yaw': ('torso', 0.843, (-0.0654, -0.0001, -0.0639), (0.0015, 0.00136, 0.00117)),
    'hip_abad': ('torso', 1.200, (0.0676, -0.0130, 0.0001), (0.00175, 0.00334, 0.00195)),
    'upper_leg': ('leg', 2.635, (-0.0011, 0.0260, -0.0788), (0.0245, 0.0260, 0.0038)),
    'lower_leg': ('leg', 0.346, (0.0052, 0.0005, -0.1316), (0.00295, 0.00294, 0.00024)),
    'foot': ('leg', 0.280, (0.0227, 0.0, -0.0139), (0.00009, 0.00081, 0.00077)),
    'shoulder': ('torso', 0.789, (0.0095, 0.0530, 0.0001), (0.00136, 0.00076, 0.00087)),
    'upper_arm': ('arm', 1.707, (0.0, 0.0, -0.12), (0.0025, 0.003, 0.002)),
    'lower_arm': ('arm', 0.348, (-0.0071, -0.0001, -0.0992), (0.0034, 0.00345, 0.00008)),
}
PER_SIDE = {'hip_yaw', 'hip_abad', 'upper_leg', 'lower_leg', 'foot', 'shoulder', 'upper_arm',
            'lower_arm'}

# Joint ranges (rad). Knee and ankle from the public description; the others it does not give:
# chosen to allow the tucks of flips (hip flexion to -2.6, shoulder pitch all round) while
# keeping the mirrored ab/ad and yaw joints symmetric (the right side's axes are negated).
RANGES = {
    'hip_yaw': (-0.8, 0.8),
    'hip_abad': (-0.6, 0.6),
    'hip_pitch': (-2.6, 1.6),
    'knee': (0.0, 3.0),
    'ankle': (-1.5, 1.5),
    'shoulder_pitch': (-3.1, 3.1),
    'shoulder_abad': (-0.3, 2.6),
    'elbow': (-2.6, 0.2),
}
# Effort and velocity limits written in the URDF are the paper's joint table (docs/robot_model.md;
# informative: the sim and planner take the real limits from config/actuators.yaml).
LIMITS = {
    'hip_yaw': (33.6, 55.0), 'hip_abad': (33.6, 55.0), 'hip_pitch': (68.0, 45.0),
    'knee': (136.0, 22.5), 'ankle': (52.2, 35.0), 'shoulder_pitch': (33.6, 55.0),
    'shoulder_abad': (33.6, 55.0), 'elbow': (52.2, 35.0),
}


def group_scale():
    groups = {}
    for name, (group, mass, _, _) in LINKS.items():
        count = 2 if name in PER_SIDE else 1
        groups[group] = groups.get(group, 0.0) + count * mass
    return {g: SPLIT[g] * TOTAL_MASS / m for g, m in groups.items()}


def fmt(values):
    return ' '.join(f'{v:.6g}' for v in values)


def inertial(link, sign, scale):
    group, mass, com, inertia = LINKS[link]
    s = scale[group]
    com = (com[0], sign * com[1], com[2])
    ixx, iyy, izz = (s * i for i in inertia)
    return (f'    <inertial>\n      <origin xyz="{fmt(com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{s * mass:.6g}"/>\n'
            f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" '
            f'izz="{izz:.6g}"/>\n    </inertial>\n')


def box(xyz, size):
    return (f'    <collision>\n      <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
            f'      <geometry><box size="{fmt(size)}"/></geometry>\n    </collision>\n')


def cylinder(xyz, radius, length):
    return (f'    <collision>\n      <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
            f'      <geometry><cylinder radius="{radius}" length="{length}"/></geometry>\n'
            f'    </collision>\n')


def link(name, body=''):
    return f'  <link name="{name}">\n{body}  </link>\n'


def revolute(name, parent, child, xyz, rpy, axis, kind):
    lo, hi = RANGES[kind]
    effort, velocity = LIMITS[kind]
    return (f'  <joint name="{name}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n    <axis xyz="{fmt(axis)}"/>\n'
            f'    <limit lower="{lo}" upper="{hi}" effort="{effort}" velocity="{velocity}"/>\n'
            f'  </joint>\n')


def fixed(name, parent, child, xyz):
    return (f'  <joint name="{name}" type="fixed">\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n  </joint>\n')


def leg_chain(side, sign, scale):
    p = side
    out = []
    # Leg.
    out.append(revolute(f'{p}_hip_yaw', 'base', f'{p}_hip_yaw_link', (0, sign * 0.082, 0),
                        (0, -0.174533, 0), (0, 0, -sign), 'hip_yaw'))
    out.append(link(f'{p}_hip_yaw_link', inertial('hip_yaw', sign, scale)))
    out.append(revolute(f'{p}_hip_abad', f'{p}_hip_yaw_link', f'{p}_hip_abad_link',
                        (-0.06435, 0, -0.07499), (0, 0.436332, 0), (sign, 0, 0), 'hip_abad'))
    out.append(link(f'{p}_hip_abad_link', inertial('hip_abad', sign, scale)))
    out.append(revolute(f'{p}_hip_pitch', f'{p}_hip_abad_link', f'{p}_upper_leg',
                        (0.08837, -sign * 0.00284, -0.01385), (0, -0.261799, 0), (0, 1, 0),
                        'hip_pitch'))
    out.append(link(f'{p}_upper_leg', inertial('upper_leg', sign, scale)
                    + cylinder((-0.0065, 0, -0.125), 0.035, 0.17)))
    out.append(revolute(f'{p}_knee', f'{p}_upper_leg', f'{p}_lower_leg',
                        (-0.01306, 0, -0.24916), (0, 0, 0), (0, 1, 0), 'knee'))
    out.append(link(f'{p}_lower_leg', inertial('lower_leg', sign, scale)
                    + cylinder((0, 0, -0.14), 0.025, 0.2)))
    out.append(revolute(f'{p}_ankle', f'{p}_lower_leg', f'{p}_foot', (0, 0, -0.2785), (0, 0, 0),
                        (0, 1, 0), 'ankle'))
    # Toe and heel boxes: their bottom faces are at the contact points' height (z = -0.03),
    # centred under the toe and heel contact points.
    out.append(link(f'{p}_foot', inertial('foot', sign, scale)
                    + box((0.085, 0, -0.02), (0.08, 0.04, 0.02))
                    + box((-0.05, 0, -0.02), (0.06, 0.04, 0.02))))
    out.append(fixed(f'{p}_toe_fixed', f'{p}_foot', f'{p}_toe', (0.085, 0, -0.03)))
    out.append(link(f'{p}_toe'))
    out.append(fixed(f'{p}_heel_fixed', f'{p}_foot', f'{p}_heel', (-0.05, 0, -0.03)))
    out.append(link(f'{p}_heel'))
    return ''.join(out)


def arm_chain(side, sign, scale):
    p = side
    out = []
    out.append(revolute(f'{p}_shoulder_pitch', 'base', f'{p}_shoulder_link',
                        (0.01911, sign * 0.17608, 0.30392), (0, 0, 0), (0, 1, 0),
                        'shoulder_pitch'))
    out.append(link(f'{p}_shoulder_link', inertial('shoulder', sign, scale)))
    out.append(revolute(f'{p}_shoulder_abad', f'{p}_shoulder_link', f'{p}_upper_arm',
                        (0, sign * 0.0576, 0), (0, 0, 0), (sign, 0, 0), 'shoulder_abad'))
    out.append(link(f'{p}_upper_arm', inertial('upper_arm', sign, scale)
                    + cylinder((0, 0, -0.13), 0.03, 0.2)))
    out.append(revolute(f'{p}_elbow', f'{p}_upper_arm', f'{p}_lower_arm', (0, 0, -0.26),
                        (0, 0, 0), (0, 1, 0), 'elbow'))
    out.append(link(f'{p}_lower_arm', inertial('lower_arm', sign, scale)
                    + cylinder((0, 0, -0.14), 0.025, 0.22)))
    out.append(fixed(f'{p}_hand_fixed', f'{p}_lower_arm', f'{p}_hand', (0, 0, -0.27)))
    out.append(link(f'{p}_hand'))
    return ''.join(out)


def main():
    scale = group_scale()
    body = inertial('base', 1, scale) + box((0.023, 0, 0.08), (0.15, 0.3, 0.35))
    text = ('<?xml version="1.0"?>\n'
            '<!-- Generated by tools/generate_urdf.py: edit that script, not this file. -->\n'
            '<robot name="mit_humanoid">\n'
            '  <mujoco>\n    <compiler fusestatic="false" discardvisual="true" '
            'balanceinertia="false" autolimits="true" angle="radian"/>\n  </mujoco>\n'
            + link('base', body)
            # Chain order = Pinocchio's and MuJoCo's joint order = JOINT_NAMES.
            + leg_chain('left', 1, scale) + arm_chain('left', 1, scale)
            + leg_chain('right', -1, scale) + arm_chain('right', -1, scale) + '</robot>\n')
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, '..', 'urdf', 'mit_humanoid.urdf')
    with open(path, 'w') as f:
        f.write(text)
    print(f'wrote {os.path.normpath(path)}; scale factors '
          + ', '.join(f'{g} {s:.4f}' for g, s in scale.items()))


if __name__ == '__main__':
    main()
