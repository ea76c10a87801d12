"""Plain-numpy control laws for the skid-steering robot.

Nothing in this package imports ``mujoco`` or ``ssmr_mj``: a law can be tested and reused without
a simulator.
"""
