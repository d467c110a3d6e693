"""The impact's centroidal dynamics, shared by a controller that predicts it and the checks that
measure it after the fact (ROS-free, numpy only).

The ground's impulse acts at the feet, so the whole body's angular momentum about the feet's
centre r_c, L_c = L_G + (r_G - r_c) x m v_G, carries through the impact; once the landing has
stopped the turn it is the CoM moving at v = (L_c,y, -L_c,x) / (m h) at its height h over the
feet, and the linear inverted pendulum stops over xi = (r_G - r_c)_xy + v sqrt(h / g), from
the feet's centre (docs/control_equations.md, Flight). The WBIC predicts xi in flight
(humanoid_wbic.touchdown_timing), the run report measures it at the touchdown
(humanoid_recording.report.physics): both from here, so neither package imports the other.
"""
import math

import numpy as np

from humanoid_description.model import GRAVITY


def momentum_about_feet(angular_momentum, feet_offset, linear_momentum):
    """L_c = L_G + (r_G - r_c) x p (world, kg m^2/s): the centroidal angular momentum L_G moved
    to the feet's centre; feet_offset = r_c - r_G (m), p = m v_G the linear momentum."""
    return angular_momentum + np.cross(-np.asarray(feet_offset, dtype=float), linear_momentum)


def impact_capture_point(momentum_about_feet, feet_offset, mass, gravity=GRAVITY):
    """(2,) m: where the linear inverted pendulum of the landing stops, from the feet's centre
    (x y, world), when the momentum about the feet L_c is the CoM's horizontal motion at the
    height h = -feet_offset_z over them. feet_offset: feet's centre - CoM (m).

    :raises ValueError: without a positive mass or with the feet not below the CoM.
    """
    momentum = np.asarray(momentum_about_feet, dtype=float)
    offset = np.asarray(feet_offset, dtype=float)
    height = -float(offset[2])
    if not mass > 0.0:
        raise ValueError(f'the mass must be positive, not {mass}')
    if not height > 0.0:
        raise ValueError(f'the feet are not below the CoM (offset z {offset[2]:.3f} m)')
    speed = np.array([momentum[1], -momentum[0]]) / (mass * height)
    return -offset[:2] + speed * math.sqrt(height / gravity)
