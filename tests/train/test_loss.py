"""The loss weighting w(t) and the two loss terms on hand-made inputs."""

from __future__ import annotations

import pytest
import torch

from train.loss import close_weight, deepsocnav_loss


def test_close_weight_is_c_strictly_below_beta() -> None:
    min_p = torch.tensor([0.0, 0.05, 0.0714, 0.0715, 0.5, 1.0])
    w = close_weight(min_p, beta=0.0715, c=2.0)
    assert w.tolist() == [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]
    assert close_weight(min_p, beta=0.0, c=3.0).tolist() == [1.0] * 6


def test_loss_terms_by_hand() -> None:
    v_pred = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    v_true = torch.tensor([[0.0, 0.0], [3.0, 4.0]])  # squared errors 1 and 25
    d_pred = torch.zeros(2, 2, 2)
    d_true = torch.tensor([[[1.0, 1.0], [1.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])  # pixel means 1 and 0.25
    min_p = torch.tensor([0.01, 0.9])  # first window is close: weight c = 2
    terms = deepsocnav_loss(v_pred, v_true, d_pred, d_true, min_p, k=0.1, beta=0.07, c=2.0, depth_reduction="mean")
    assert terms.velocity.item() == pytest.approx((2 * 1 + 1 * 25) / 2)
    assert terms.depth.item() == pytest.approx((2 * 1.0 + 1 * 0.25) / 2)
    assert terms.total.item() == pytest.approx(13.5 + 0.1 * 1.125)


def test_no_depth_head_means_no_depth_term() -> None:
    v = torch.ones(3, 2)
    terms = deepsocnav_loss(v, v + 1, None, torch.rand(3, 4, 4), torch.zeros(3), k=0.1, beta=0.07, c=2.0, depth_reduction="mean")
    assert terms.depth.item() == 0.0
    assert terms.total.item() == pytest.approx(terms.velocity.item()) == pytest.approx(4.0)


def test_keyframe_weights_multiply_the_close_weight() -> None:
    """loss.keyframe_mps: each window weighted w(t) (1 + ||v_{t+1} - v_t|| / keyframe_mps), the latter
    factors over their batch mean, in both terms."""
    v_pred = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    v_true = torch.tensor([[0.0, 0.0], [3.0, 4.0]])  # squared errors 1 and 25
    d_pred = torch.zeros(2, 2, 2)
    d_true = torch.tensor([[[1.0, 1.0], [1.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    min_p = torch.tensor([0.01, 0.9])  # close weights 2 and 1
    change = torch.tensor([0.0, 0.3])  # keyframe factors 1 and 1 + 0.3 / 0.1 = 4, over their mean: 0.4 and 1.6
    terms = deepsocnav_loss(v_pred, v_true, d_pred, d_true, min_p, k=0.1, beta=0.07, c=2.0, depth_reduction="mean",
                            velocity_change=change, keyframe_mps=0.1)
    assert terms.velocity.item() == pytest.approx((2 * 0.4 * 1 + 1.6 * 25) / 2)
    assert terms.depth.item() == pytest.approx((2 * 0.4 * 1.0 + 1.6 * 0.25) / 2)
    plain = deepsocnav_loss(v_pred, v_true, d_pred, d_true, min_p, k=0.1, beta=0.07, c=2.0, depth_reduction="mean",
                            velocity_change=change, keyframe_mps=None)
    assert plain.velocity.item() == pytest.approx(13.5)  # off: the changes are ignored
    with pytest.raises(ValueError, match="velocity_change"):
        deepsocnav_loss(v_pred, v_true, d_pred, d_true, min_p, k=0.1, beta=0.07, c=2.0, depth_reduction="mean",
                        keyframe_mps=0.1)
