"""The landing reference of the paper (Section III-B, after eq. (21)).

* CoM x, y: over the centre of the contact points in contact (the paper: all four, the robot
  lands on full contact). The contact points come from the robot state at every solve, so a
  foot that slips moves the target with it.
* CoM z: ``height_offset`` (0.05 m) above the CoM height at touchdown, latched at touchdown,
  and (not in the paper) at most ``max_height`` over the contact points: the stand's CoM
  height. A flip off the platform touched down at 0.634 m, so its set-point was 0.684 m, above
  the 0.63 m stand with the knees near straight: the MPC pushed the robot off the ground again.
* Orientation: the landing (touchdown) posture, pitch clipped to +-``pitch_limit`` (0.8 rad).
* Velocities: zero.

Trajectory: a constant set-point over the horizon, x_ref(k) = x_set for k = 1..N, as in the
paper. An interpolation from the current state would be a second, hand-made plan of the landing
layered on top of the one the MPC optimises; with the constant set-point the MPC itself decides
how fast to absorb the impact, through Q and R, over its 1.5 s horizon; the closed-loop tests
show it settling within 1.5 s.
"""

import numpy as np
from humanoid_description.joints import NUM_CONTACTS

from humanoid_mpc.lumped_mass import (
    ORIENTATION,
    POSITION,
    STATE_DIM,
    as_contacts,
    as_state,
)
from humanoid_mpc.rotation import PITCH, ROLL, YAW

Z_AXIS = 2


def as_contact_mask(contact_mask, horizon=None):
    """A boolean contact mask (NUM_CONTACTS,), or (horizon, NUM_CONTACTS) if horizon is given.

    Accepts booleans or 0/1 numbers; a (NUM_CONTACTS,) mask is broadcast over the horizon.
    """
    mask = np.asarray(contact_mask)
    if mask.dtype != bool:
        if not np.issubdtype(mask.dtype, np.number) or not np.all(np.isin(mask, (0, 1))):
            raise ValueError(f'contact_mask must hold booleans or 0/1, got {contact_mask!r}')
        mask = mask.astype(bool)
    if horizon is None:
        if mask.shape != (NUM_CONTACTS,):
            raise ValueError(f'contact_mask must have shape ({NUM_CONTACTS},), not {mask.shape}')
        return mask
    if mask.shape == (NUM_CONTACTS,):
        return np.broadcast_to(mask, (horizon, NUM_CONTACTS)).copy()
    if mask.shape != (horizon, NUM_CONTACTS):
        raise ValueError(f'contact_mask must have shape ({NUM_CONTACTS},) or '
                         f'({horizon}, {NUM_CONTACTS}), not {mask.shape}')
    return mask


def contact_centre(contacts, contact_mask=None):
    """Mean of the contact points in contact (all of them if no mask); ValueError if none."""
    points = as_contacts(contacts)
    mask = np.ones(NUM_CONTACTS, dtype=bool) if contact_mask is None \
        else as_contact_mask(contact_mask)
    if not mask.any():
        raise ValueError('no contact point in contact: the landing reference is undefined')
    return points[mask].mean(axis=0)


class LandingReference:
    """The paper's landing set-point: touchdown values latched, contacts read at every solve."""

    def __init__(self, touchdown_state, height_offset, pitch_limit, landing_tilt=None,
                 landing_yaw=None, max_height=None):
        """Latch the touchdown CoM height and posture from ``touchdown_state`` (12,).

        height_offset: m above the touchdown CoM height, >= 0. pitch_limit: rad, in (0, pi/2).
        max_height: m, the highest set-point over the centre of the contact points (> 0), when
        given (the stand's CoM height).
        landing_tilt: (roll, pitch) rad of the planned landing posture, when known.
        landing_yaw: rad, the planned landing yaw, when known.

        The paper: the desired orientation is that of the landing posture, its pitch kept
        under 0.8 rad. So roll and pitch come from the plan's landing posture (every plan lands
        near upright: its terminal set), not from the touchdown: a pitch or roll error at
        touchdown kept as the set-point holds the CoM over the toes or one foot in the air.
        Without a plan: roll 0, the touchdown pitch. Yaw: the plan's too (taken
        within pi of the touchdown yaw), as landed without one: a spin lands still turning at
        the flight's 6-7 rad/s, and a set-point at the touchdown yaw let that overshoot stay
        (a 180 deg spin ended at 197 deg).
        """
        state = as_state(touchdown_state, 'touchdown_state')
        height_offset = float(height_offset)
        pitch_limit = float(pitch_limit)
        if not np.isfinite(height_offset) or height_offset < 0.0:
            raise ValueError(f'height_offset must be finite and >= 0, not {height_offset}')
        if not 0.0 < pitch_limit < np.pi / 2:
            raise ValueError(f'pitch_limit must be in (0, pi/2), not {pitch_limit}')
        if max_height is not None:
            max_height = float(max_height)
            if not (np.isfinite(max_height) and max_height > 0.0):
                raise ValueError(f'max_height must be finite and > 0, not {max_height}')
        self._max_height = max_height
        self._height = state[POSITION][Z_AXIS] + height_offset
        orientation = state[ORIENTATION].copy()
        if landing_tilt is None:
            orientation[ROLL] = 0.0
        else:
            tilt = np.asarray(landing_tilt, dtype=float)
            if tilt.shape != (2,) or not np.all(np.isfinite(tilt)):
                raise ValueError(f'landing_tilt must be two finite angles, not {landing_tilt}')
            orientation[ROLL], orientation[PITCH] = tilt
        if landing_yaw is not None:
            landing_yaw = float(landing_yaw)
            if not np.isfinite(landing_yaw):
                raise ValueError(f'landing_yaw must be finite, not {landing_yaw}')
            turns = np.round((orientation[YAW] - landing_yaw) / (2.0 * np.pi))
            orientation[YAW] = landing_yaw + 2.0 * np.pi * turns
        orientation[PITCH] = np.clip(orientation[PITCH], -pitch_limit, pitch_limit)
        self._orientation = orientation

    @property
    def height(self):
        """The latched CoM height of the set-point, m (world z), before the max_height cap."""
        return self._height

    def height_over(self, centre_z):
        """The set-point's CoM height (world z) over contacts whose centre is at centre_z."""
        if self._max_height is None:
            return self._height
        return min(self._height, centre_z + self._max_height)

    @property
    def orientation(self):
        """The Euler angles (roll, pitch, yaw) of the set-point (a copy)."""
        return self._orientation.copy()

    def setpoint(self, contacts, contact_mask=None):
        """The set-point state (12,) over the current contact points (NUM_CONTACTS, 3)."""
        target = np.zeros(STATE_DIM)
        target[ORIENTATION] = self._orientation
        centre = contact_centre(contacts, contact_mask)
        target[POSITION] = np.array([centre[0], centre[1], self.height_over(centre[2])])
        return target

    def trajectory(self, contacts, horizon, contact_mask=None):
        """The constant reference x_ref(k), k = 1..horizon, as an array (horizon, 12)."""
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f'horizon must be a positive integer, not {horizon!r}')
        return np.tile(self.setpoint(contacts, contact_mask), (int(horizon), 1))

