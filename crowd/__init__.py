"""Shared crowd behaviour: ORCA local avoidance, the Social Force Model and grid path planning.

Used by the factory's synthetic random-goal agents and by the evaluator's ORCA and SFM baselines; depends
only on numpy, scipy and shapely (plus :mod:`common.errors` for the user-facing error type).

Typical loop (10 Hz): plan once per agent, then every step head for the next waypoint::

    planner = GridPlanner(polygons, bounds_m, clearance_m=0.3, resolution_m=0.1)
    sim = OrcaSimulator(OrcaParams(), polygons, seed=seed)
    start, goal = planner.sample_start_goal(rng, min_distance_m=5.0)
    follower = PathFollower(planner.plan(start, goal), reach_radius_m=0.5)
    ...
    index = follower.next_index(position, index)
    pref = preferred_velocities(positions, targets, speeds, dt_s)
    velocities = sim.step_velocities(positions, velocities, pref, max_speeds, dt_s, reactive_mask)
    positions = positions + velocities * dt_s
"""

from crowd.obstacles import ObstacleSegments
from crowd.orca import OrcaParams, OrcaSimulator, preferred_velocities
from crowd.planner import GridPlanner, PathFollower, PlanningError
from crowd.social_force import SocialForceModel, SocialForceParams

__all__ = [
    "GridPlanner",
    "ObstacleSegments",
    "OrcaParams",
    "OrcaSimulator",
    "PathFollower",
    "PlanningError",
    "SocialForceModel",
    "SocialForceParams",
    "preferred_velocities",
]
