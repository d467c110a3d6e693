"""Array fields of ROS messages set from numpy arrays without the per-element checks.

The generated message classes store a ``float64[]`` field as an ``array.array('d')``; a value
given as a list is checked element by element first (type and range: ~10 us for 16 values on
this machine, several fields per message at 500 Hz), an ``array.array`` of the right type code
is taken as it is. ``float64_array`` builds that array from the numpy array's own bytes: the
same float64 values, bit for bit, as ``values.tolist()`` gave.
"""
import array

import numpy as np


def float64_array(values):
    """array.array('d') of the values (any array-like; converted to float64, flattened)."""
    return array.array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())
