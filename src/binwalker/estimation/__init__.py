"""Proprioceptive state estimation: simulated sensors (`sensors`), attitude (`attitude`), leg
odometry (`leg_odometry`), the velocity Kalman filter (`filter`), the 500 Hz estimator
(`estimator.StateEstimator`, settings in `config`), and its evaluation against the
simulator's truth (`metrics`, `episode`, `evaluate`: `binwalker eval estimator`); the map pose
from fiducial tags (`localisation.Localiser`)."""
