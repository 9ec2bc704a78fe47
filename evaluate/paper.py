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
from pathlib import Path
from typing import Final

from evaluate.types import PolicyEntry

# paper row (a policy config's ``paper`` key) -> (social score, collisions, success)
SOCIAL: Final = {
    "gt": (0.034, None, None),
    "orca": (0.067, None, 1.0),
    "sfm": (0.054, 0.037, 1.0),
    "deepsocnav": (0.040, 0.018, 1.0),
}
# paper row -> (ADE m, FDE m)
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


def paper_numbers(entry: PolicyEntry, checkpoint_rows: int, ablations: bool = False) -> dict[str, float | None]:
    """The paper's numbers a report row compares with (None = the paper has none).

    A row compares with its policy's ``paper`` row, except that among several checkpoint rows only
    the ``full`` variant does; with ``ablations`` the other variants compare with their ablation row.

    Args:
        entry: the row.
        checkpoint_rows: how many rows of the report are checkpoints.
        ablations: fall back to the ablation row of the variant named in the label.

    Returns:
        ``social_score``, ``collisions``, ``success``, ``ade_m``, ``fde_m`` -> value or None.
    """
    variant = ablation_variant(entry.label)
    main = entry.checkpoint is None or checkpoint_rows == 1 or variant == "full"
    if main:
        social, distance = SOCIAL.get(entry.paper or "", (None,) * 3), DISTANCE.get(entry.paper or "", (None,) * 2)
    else:
        row = ABLATION.get(variant or "", (None,) * 4) if ablations else (None,) * 4
        social, distance = (row[0], row[1], None), (row[2], row[3])
    return {"social_score": social[0], "collisions": social[1], "success": social[2], "ade_m": distance[0],
            "fde_m": distance[1]}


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


def checkpoint_name(path: str) -> str:
    """The name a checkpoint's report row carries in brackets: the ablation variant named in its path,
    else its training run's directory name (the parent of ``checkpoints/``), else the file's parent for a
    bare ``policy.pt``, else the file's stem (an exported checkpoint: ``egoPace-cpu_2k-policy.pt`` ->
    ``egoPace-cpu_2k-policy``, so two exports side by side in one directory keep distinct names)."""
    variant = ablation_variant(path)
    if variant:
        return variant
    p = Path(path)
    if p.parent.name == "checkpoints":
        return p.parent.parent.name
    return (p.parent.name or p.stem) if p.name == "policy.pt" else p.stem
