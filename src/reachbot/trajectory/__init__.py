"""Trajectories that respect every limit: the paper's paths timed by time-optimal path
parametrisation under the actuator, structural and grip limits of the controller's own force
distribution (:mod:`reachbot.trajectory.optimise`), what each demand costs the robot
(:mod:`reachbot.trajectory.loads`) and an independent check of a timed plan
(:mod:`reachbot.trajectory.check`). Needs the ``trajectory`` extra (``toppra``)."""
