"""DeepSocNav trainer: factory shards -> T-frame windows -> CNN+LSTM policy -> checkpoints.

Running it::

    python -m train.run                                            # pre-train + fine-tune, preset=cpu
    python -m train.run -m experiment=full,noAux,T1,halfPreTrain,noPreTrain
    python -m train.run preset=paper                               # 320x240, 15 + 10 epochs (GPU)
    python -m train.run data.root=/tmp 'stages.finetune.datasets=[hotel_full]'
    python -m train.run hydra.run.dir=outputs/train/X              # the same command again continues it
    torchrun --standalone --nproc_per_node=2 -m train.run hydra.run.dir=outputs/train/ddp

A run directory holds ``config.yaml`` (resolved), ``checkpoints/{last,pretrain,policy}.pt``,
``metrics.csv``, ``tb/`` (TensorBoard) and ``results.json``.

Using a trained policy (the evaluator's API)::

    from train import DeepSocNavPolicy
    policy = DeepSocNavPolicy.load(".../checkpoints/policy.pt")  # CPU by default; device="cuda"
    policy.reset()                                  # at the start of every episode
    p = policy.prepare_depth(depth_mm)              # (H, W) uint16 mm from the 320x240 camera
                                                    #   -> (h, w) float32 p at the model's input size
    v = policy.step(p, position_m, goal_m)          # (2,) float32 world-frame velocity, m/s

``policy.inputs`` (:class:`~train.checkpoint.PolicyInputs`) gives T, the input and native sizes,
d_max and the pooling. Lower level: ``load_policy_model(path) -> (model, normaliser, cfg)`` and
``predict_velocity(model, normaliser, depth_p (K, h, w), positions_m (K, 2), goal_m (2,)) -> (2,)``
for a stateless call on the last K <= T observations (fewer than T are padded with the oldest,
as in training); ``downscale_depth(p, (h, w), pool)`` and ``depth_mm_to_p(mm, d_max)`` are the
exact input transforms of the training loader.

Modules: ``config`` (schemas), ``index`` (which trajectories, from metadata), ``windows``
(window formation and shuffling), ``data`` (WebDataset pipeline, per-rank/worker plans),
``inputs`` (downscaling, coordinate normalisation), ``model``, ``loss``, ``loop`` (an epoch),
``trainer`` (stages, resume, outputs), ``setup``, ``checkpoint``, ``policy``, ``distributed``,
``metrics_log``, ``bench`` (throughput), ``export`` (a checkpoint's acting part), ``depth_reliance``
(does a checkpoint use its depth view), ``run`` (Hydra entry point).
"""

from importlib import import_module
from typing import Any

# Imported lazily, so that entry points can set process-wide knobs (train.run's OMP_WAIT_POLICY)
# before torch loads its OpenMP runtime.
_EXPORTS = {
    "DeepSocNavPolicy": "train.policy", "predict_velocity": "train.policy", "PolicyInputs": "train.checkpoint",
    "load_policy_model": "train.checkpoint", "PositionNormaliser": "train.inputs", "depth_mm_to_p": "train.inputs",
    "downscale_depth": "train.inputs",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'train' has no attribute {name!r}")
    return getattr(import_module(_EXPORTS[name]), name)
