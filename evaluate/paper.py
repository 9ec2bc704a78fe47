"""The DeepSocNav paper's published online-evaluation numbers (de Vicente & Soto), printed beside ours.

Source: ``/work/shared/paper/deepsocnav.tex``, Tables "Social results in online evaluation"
(``table:Social_Results``), "Distance relative to GT during testing" (``table:Distance_results``)
and "Ablation results of online evaluation" (``table:Sensibility_results``). ``None`` = the paper
prints "-". The paper's RVO is Unity NavMesh's RVO; ours is RVO2's ORCA (``orca``). The paper does
not define "Collisions" further ("number of collisions"); we print it beside our collisions per
episode. NaviGAN is not re-implemented (its row is the paper's only).
"""

from __future__ import annotations

import re
from typing import Final

# policy kind -> (social score, collisions, success)
SOCIAL: Final = {
    "gt": (0.034, None, None),
    "orca": (0.067, None, 1.0),
    "sfm": (0.054, 0.037, 1.0),
    "deepsocnav": (0.040, 0.018, 1.0),
}
# policy kind -> (ADE m, FDE m)
DISTANCE: Final = {
    "orca": (0.20, 0.20),
    "sfm": (0.20, 0.16),
    "navigan": (0.43, 0.74),
    "deepsocnav": (0.24, 0.34),
}
# ablation variant -> (social score, collisions, ADE m, FDE m)
ABLATION: Final = {
    "full": (0.040, 0.018, 0.24, 0.34),
    "noAux": (0.042, 0.037, 0.24, 0.20),
    "T1": (0.051, 0.018, 0.32, 0.52),
    "halfPreTrain": (0.041, 0.056, 0.27, 0.34),
    "noPreTrain": (0.047, 0.094, 0.33, 0.41),
}


def ablation_variant(text: str) -> str | None:
    """The paper's ablation variant named in a checkpoint path or label, if any.

    Matches a whole path component or ``key=value`` part, case-insensitively
    (``multirun/x/experiment=noAux/checkpoints/policy.pt`` -> ``noAux``).
    """
    parts = [p for p in re.split(r"[/\\=,\[\]]", text) if p]
    by_lower = {name.lower(): name for name in ABLATION}
    for part in reversed(parts):
        if part.lower() in by_lower:
            return by_lower[part.lower()]
    return None
