"""Layout of one knot X_k of eq. (6)-(7): names and slices, in the order of the formulation.

X_k = [q (22), qd (22), r, rd, rdd, h, hd (3 each), c (12), f (12)]: 83 values, with
q = [base position p, orientation angles alpha, joints s] and qd = [pd, alphad, sd] (see
kinematics.py). Forces are stored in N in every array outside the NLP; inside it the force
variables are scaled by FORCE_SCALE (a quarter of the body weight) for conditioning.
"""

from humanoid_description.model import GRAVITY  # noqa: F401 (the planner's gravity)

from humanoid_planner.kinematics import NC, NJ, NQ

BLOCKS = (
    ('base_position', 3), ('base_orientation', 3), ('joint_position', NJ),
    ('base_velocity', 3), ('base_angular_rate', 3), ('joint_velocity', NJ),
    ('com_position', 3), ('com_velocity', 3), ('com_acceleration', 3),
    ('cam', 3), ('cam_rate', 3),
    ('contact_position', 3 * NC), ('contact_force', 3 * NC),
)


def _slices():
    out, start = {}, 0
    for name, size in BLOCKS:
        out[name] = slice(start, start + size)
        start += size
    return out, start


SLICES, NX = _slices()
Q = slice(0, NQ)
QD = slice(NQ, 2 * NQ)
R = SLICES['com_position']
RD = SLICES['com_velocity']
RDD = SLICES['com_acceleration']
H = SLICES['cam']
HD = SLICES['cam_rate']
C = SLICES['contact_position']
F = SLICES['contact_force']
