"""Where a standing robot's feet point, from its four contact points (joints.CONTACT_NAMES)."""
import math

import numpy as np

from humanoid_description.joints import CONTACT_NAMES, SIDES

# (toe, heel) indices of each foot, in SIDES order.
FOOT_POINTS = tuple((CONTACT_NAMES.index(f'{side}_toe'), CONTACT_NAMES.index(f'{side}_heel'))
                    for side in SIDES)


def feet_heading(points):
    """Mean heading (rad) of the two feet, each the direction from its heel point to its toe
    point in the world x-y plane. points: (4, 3) contact positions in CONTACT_NAMES order."""
    points = np.asarray(points, dtype=float).reshape(len(CONTACT_NAMES), 3)
    sines = cosines = 0.0
    for toe, heel in FOOT_POINTS:
        along = points[toe] - points[heel]
        angle = math.atan2(along[1], along[0])
        sines, cosines = sines + math.sin(angle), cosines + math.cos(angle)
    return math.atan2(sines, cosines)
