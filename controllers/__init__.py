"""Control laws for the skid-steering robot: plain numpy and compiled kernels (numba).

Each law is one compiled per-robot function, looped over a batch of N robots
(``controllers.laws`` has the batch protocols); the single-robot classes are facades over a batch
of one. Nothing in this package imports ``mujoco`` or ``ssmr_mj``: a law can be tested and reused
without a simulator.
"""
