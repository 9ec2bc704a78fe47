"""Ground-truth replay: the reference row (the replaced pedestrian walks as recorded)."""

from __future__ import annotations

import numpy as np

from evaluate.policies.base import Policy
from evaluate.types import Observation


class GroundTruthPolicy(Policy):
    """Moves the agent to the next recorded position at every step; stands once the track ends.

    Not capped: the replay must reproduce the data, annotation jumps included, so that its ADE is
    exactly zero and its social score is the dataset's own.
    """

    capped = False

    def act(self, obs: Observation) -> np.ndarray:
        gt = self.episode.gt_positions_m
        if obs.step + 1 >= len(gt):
            return np.zeros(2)
        return (gt[obs.step + 1] - obs.position_m) / obs.dt_s
