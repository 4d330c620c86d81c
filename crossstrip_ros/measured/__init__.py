"""
Measured shapes of the prototype (no ROS): load, compare with the model, calibrate, plot.

The input is a CSV with one row per measured point, ``q1, q2, s, x, y, z`` in metres, as the
paper measured them with an optical tracker (9 points per pose: the base, seven marks from
10 mm along the sheath, and the tip).
"""
