"""Motor, gear and battery model of the MIT Humanoid, eq. (1)-(5): a plain library."""
