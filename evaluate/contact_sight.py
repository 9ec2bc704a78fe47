"""Where each pedestrian collision came from, as the agent's camera saw it: could a policy that sees have avoided it?

A pedestrian contact *event* is counted as in :class:`evaluate.metrics.Collisions` (each maximal run of steps at
a centre distance below twice the body radius counts once). For each event starting at step ``k`` this
measure looks back ``lookback_s`` seconds, to step ``max(0, k - round(lookback_s / dt))``, and asks whether that
pedestrian was then in the camera's view: present, nearer than the camera's range, and within half the
horizontal field of view of the agent's heading (the camera looks along it). It also takes the bearing at step
``k`` itself: a contact more than 90 deg off the heading is one the agent was walked into from the side or
behind. The replayed pedestrians never react, so these shares bound what a policy that avoids what it sees
could remove.

Keys (counts per episode, like ``ped_collisions``): ``ped_collisions_in_view`` (events whose pedestrian was in
view ``lookback_s`` before) and ``ped_collisions_behind`` (events whose bearing at contact exceeds 90 deg).
"""

from __future__ import annotations

import math

import numpy as np

from common.geometry import bearing_off_heading_rad, in_view
from evaluate.types import EpisodeSpec, StepState


def bearing_rad(agent_xy_m: np.ndarray, heading_rad: float, other_xy_m: np.ndarray) -> float:
    """Angle of ``other`` off the heading, in [0, pi]: 0 straight ahead, pi straight behind."""
    return float(bearing_off_heading_rad(agent_xy_m, heading_rad, other_xy_m)[0])


class ContactSight:
    """Per pedestrian contact event: was the pedestrian in view ``lookback_s`` before, and did it come from behind.

    Args:
        body_radius_m: every body's radius (contacts at twice it), metres.
        hfov_deg: the camera's horizontal field of view, degrees.
        max_range_m: the camera's range, metres.
        lookback_s: how long before the contact the view is checked, seconds.
    """

    def __init__(self, body_radius_m: float, hfov_deg: float, max_range_m: float, lookback_s: float = 1.0) -> None:
        if not (lookback_s >= 0 and 0 < hfov_deg < 360 and max_range_m > 0):
            raise ValueError(f"ContactSight: lookback_s {lookback_s}, hfov_deg {hfov_deg}, max_range_m {max_range_m}")
        self.contact_m, self.half_fov_rad = 2.0 * body_radius_m, math.radians(hfov_deg) / 2.0
        self.max_range_m, self.lookback_s = max_range_m, lookback_s
        self._lookback_steps = 0
        self._states: list[StepState] = []

    def reset(self, episode: EpisodeSpec) -> None:
        self._lookback_steps = int(round(self.lookback_s / episode.dt_s))
        self._states = []

    def update(self, state: StepState) -> None:
        self._states.append(state)

    def _seen(self, step: int, key: str) -> bool:
        state = self._states[step]
        keys = state.crowd.keys
        if key not in keys:
            return False
        other = state.crowd.positions_m[keys.index(key)]
        return bool(in_view(state.position_m, state.heading_rad, other, self.half_fov_rad, self.max_range_m)[0])

    def result(self) -> dict[str, float]:
        in_view = behind = 0
        previous: set[str] = set()
        for step, state in enumerate(self._states):
            current = set(state.pedestrians_within(self.contact_m))
            for key in current - previous:
                in_view += self._seen(max(0, step - self._lookback_steps), key)
                other = state.crowd.positions_m[state.crowd.keys.index(key)]
                behind += bearing_rad(state.position_m, state.heading_rad, other) > math.pi / 2
            previous = current
        return {"ped_collisions_in_view": float(in_view), "ped_collisions_behind": float(behind)}
