"""stance.feet_heading: the heading of the feet from their toe and heel points."""
import math

import numpy as np
import pytest

from humanoid_description.stance import feet_heading


def foot(centre, heading, length=0.14):
    """(toe, heel) points of a foot of that length at centre (x, y), pointing along heading."""
    along = 0.5 * length * np.array([math.cos(heading), math.sin(heading), 0.0])
    middle = np.array([centre[0], centre[1], 0.0])
    return [middle + along, middle - along]


def test_square_feet_point_where_they_point():
    for heading in (0.0, 1.2, -2.9, math.pi):
        c, s = math.cos(heading), math.sin(heading)
        points = foot((-0.08 * s, 0.08 * c), heading) + foot((0.08 * s, -0.08 * c), heading)
        assert math.cos(feet_heading(points) - heading) == pytest.approx(1.0)


def test_feet_turned_apart_give_their_mean_also_across_pi():
    assert feet_heading(foot((0, 0.08), 0.3) + foot((0, -0.08), -0.1)) == pytest.approx(0.1)
    across = feet_heading(foot((0, 0.08), math.pi - 0.1) + foot((0, -0.08), -math.pi + 0.3))
    assert math.cos(across - (math.pi + 0.1)) == pytest.approx(1.0)


def test_the_contact_order_is_left_toe_heel_right_toe_heel():
    # The heels ahead of the toes: the feet point backwards.
    points = foot((0, 0.08), 0.0)[::-1] + foot((0, -0.08), 0.0)[::-1]
    assert abs(feet_heading(points)) == pytest.approx(math.pi)
    with pytest.raises(ValueError):
        feet_heading(np.zeros((3, 3)))
