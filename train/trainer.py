"""``train(cfg)``: pre-train on synthetic shards, fine-tune on real ones, in one call.

Stage order is ``pretrain`` then ``finetune`` (paper: 15 epochs Adam lr 1e-3, then 10 epochs
lr 1e-4). A stage without data is skipped with a logged reason (pre-training without synthetic
shards says so and fine-tuning starts from scratch); fine-tuning starts from the best pre-trained
weights (by validation loss). After each epoch rank 0 writes ``checkpoints/last.pt`` (resumable)
and, when validation improved, the stage's best (``pretrain.pt`` / ``policy.pt``), appends a row to
``metrics.csv`` and TensorBoard scalars; ``results.json`` summarises the run at the end.

The run directory (``out_dir`` or Hydra's run dir) follows :mod:`train.run_dir`: the same command on
the same directory resumes after the last completed epoch (or says it is already complete), another
config is refused with the keys that differ, ``overwrite=true`` replaces the run; ``resume=PATH``
starts a fresh directory from another run's checkpoint. Data
order depends only on ``(seed, epoch)``, so a resumed run sees the same windows as an
uninterrupted one.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import torch
from omegaconf import DictConfig, OmegaConf
from torch.nn.parallel import DistributedDataParallel

from factory.dataset.manifest import code_version
from train.checkpoint import (
    LAST_NAME,
    POLICY_NAME,
    PRETRAIN_NAME,
    Checkpoint,
    PolicyInputs,
    data_hash,
    optional_state,
    read_checkpoint,
    save_checkpoint,
)
from train.config import validate_train_config
from train.data import WindowStream, make_loader, plan_epoch
from train.distributed import (
    DistInfo,
    all_reduce_sum,
    barrier,
    broadcast_object,
    check_in_sync,
    init_distributed,
    select_device,
    set_threads,
    shutdown_distributed,
)
from train.frame_cache import open_frame_cache
from train.index import TrajectoryRef
from train.loop import Totals, train_epoch, validate
from train.metrics_log import MetricsLog
from train.model import DeepSocNav, count_parameters
from train.run_dir import CHECKPOINT_DIR, CONFIG_NAME, RESULTS_NAME, RunDirState, prepare_run_dir, trim_logs
from train.setup import (
    STAGES,
    find_resume,
    index_run,
    load_resume,
    loss_params,
    model_spec,
    normaliser_for,
    window_spec,
)

log = logging.getLogger(__name__)
BEST_NAMES = {"pretrain": PRETRAIN_NAME, "finetune": POLICY_NAME}


@dataclass(frozen=True)
class TrainReport:
    """Attributes: out_dir; policy_path (the evaluator's checkpoint); stages: name -> summary dict;
    finished: every stage ran to its end (False after ``stop_after_epochs``)."""

    out_dir: Path
    policy_path: Path
    stages: dict[str, dict[str, Any]] = field(default_factory=dict)
    finished: bool = True

    def summary(self) -> str:
        parts = [f"{name}: {s['status']}" + (f", best val {s['best_val']:.4f}" if s.get("best_val") is not None else "")
                 for name, s in self.stages.items()]
        if not self.finished:
            return f"stopped, resumable ({'; '.join(parts)}): re-run the same command to continue in {self.out_dir}"
        return f"trained -> {self.policy_path} ({'; '.join(parts)})"


def train(cfg: DictConfig, out_dir: Optional[Path] = None) -> TrainReport:
    """Run every stage of a composed trainer config.

    Args:
        cfg: the composed ``conf/train.yaml`` config.
        out_dir: run directory; default ``cfg.out_dir``, else Hydra's job output dir (rank 0's under DDP).
    """
    validate_train_config(cfg)
    device = select_device(cfg.device, int(os.environ.get("LOCAL_RANK", "0")))
    info = init_distributed(device)
    try:
        out = _out_dir(cfg, out_dir, info)
        state = RunDirState(broadcast_object(prepare_run_dir(cfg, out).value if info.is_main else None, info))
        if state is RunDirState.COMPLETE:
            return _already_complete(out)
        return Trainer(cfg, device, info, out, state).run()
    finally:
        shutdown_distributed()


def _already_complete(out_dir: Path) -> TrainReport:
    results = json.loads((out_dir / RESULTS_NAME).read_text())
    report = TrainReport(out_dir, Path(results["policy"]), results["stages"], True)
    log.info("already complete: %s (overwrite=true trains it again)", report.summary())
    return report


def _out_dir(cfg: DictConfig, chosen: Optional[Path], info: DistInfo) -> Path:
    if chosen is None and cfg.out_dir is not None:
        chosen = Path(cfg.out_dir)
    if chosen is None:
        from hydra.core.hydra_config import HydraConfig

        chosen = Path(HydraConfig.get().runtime.output_dir)
    return Path(broadcast_object(str(Path(chosen).expanduser().resolve()), info))


class Trainer:
    """One run: set-up in the constructor, stages in :meth:`run`."""

    def __init__(self, cfg: DictConfig, device: torch.device, info: DistInfo, out_dir: Path, state: RunDirState) -> None:
        self.cfg, self.device, self.info, self.out_dir, self.state = cfg, device, info, out_dir, state
        if not info.is_main:  # rank 0 reports for everyone; other ranks only warn
            logging.getLogger("train").setLevel(logging.WARNING)
        self.ckpt_dir = out_dir / CHECKPOINT_DIR
        threads = set_threads(cfg.threads, info)
        torch.manual_seed(cfg.seed)
        self.run_data = index_run(cfg)
        self.spec = model_spec(cfg, self.run_data)
        resumed_path = find_resume(cfg, out_dir, state)
        self.resumed = load_resume(resumed_path, out_dir, self.spec, data_hash(self.run_data.manifests),
                                   copy_files=info.is_main)
        if self.resumed is not None and info.is_main:
            trim_logs(out_dir, self.resumed.progress)
        barrier(info)  # rank 0 may have copied best checkpoints other ranks read (shared filesystem assumed)
        self.normaliser = normaliser_for(self.run_data, self.resumed)
        self.model = DeepSocNav(self.spec).to(device)
        if self.resumed is not None:
            self.model.load_state_dict(self.resumed.model)
        self.net = DistributedDataParallel(self.model, device_ids=[device] if device.type == "cuda" else None) \
            if info.enabled else self.model
        self.amp = cfg.amp == "on" or (cfg.amp == "auto" and device.type == "cuda")
        self.params = loss_params(cfg, self.run_data)
        self.window_spec = window_spec(cfg, self.run_data)
        self._said_in_process = False  # logged once per run (train.trainer._loader_workers)
        self.frame_cache = open_frame_cache(
            bool(cfg.data.frame_cache), [r for data in self.run_data.stages.values() for r in (*data.train, *data.val)],
            self.run_data.input_hw, str(cfg.data.pool))
        self.progress = dict(self.resumed.progress) if self.resumed else {
            "stage": STAGES[0], "epoch": 0, "stage_done": False, "completed_stages": [], "global_step": 0,
            "windows_seen": 0, "best_val": None, "best_epoch": -1}
        self.metrics = MetricsLog(out_dir if info.is_main else None)
        self.results: dict[str, dict[str, Any]] = {}
        self.epochs_run = 0
        if info.is_main and self.state is RunDirState.FRESH:
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / CONFIG_NAME).write_text(OmegaConf.to_yaml(cfg, resolve=True))
        log.info("DeepSocNav %s, %d parameters, input %dx%d, T=%d, device %s (%d threads), AMP %s, out %s",
                 "with depth head" if self.spec.depth_head else "without depth head", count_parameters(self.model),
                 self.spec.in_width_px, self.spec.in_height_px, self.spec.frames, device, threads, self.amp, out_dir)

    # ---- stages -------------------------------------------------------------------------------

    def run(self) -> TrainReport:
        completed = set(self.progress["completed_stages"])
        finished = True
        for name in STAGES:
            if name in self.run_data.skipped:
                self._note_skip(name, self.run_data.skipped[name])
            elif name in completed:
                self.results[name] = {"status": "done (before resume)", "best_val": None}
            elif finished:
                finished = self._run_stage(name)
        self.metrics.close()
        policy = self.ckpt_dir / POLICY_NAME
        if self.info.is_main:
            if finished and "finetune" not in self.run_data.stages and (self.ckpt_dir / PRETRAIN_NAME).is_file():
                shutil.copy2(self.ckpt_dir / PRETRAIN_NAME, policy)
            self._write_results(policy if finished else None)
        return TrainReport(self.out_dir, policy, self.results, finished)

    def _note_skip(self, name: str, reason: str) -> None:
        self.results[name] = {"status": f"skipped: {reason}", "best_val": None}
        if name == "pretrain" and self.cfg.stages.pretrain.enabled:
            log.warning("PRE-TRAINING SKIPPED: %s. Fine-tuning starts from scratch (same as noPreTrain). "
                        "Make synthetic shards with: python -m factory.run +scene=hotel agents=synthetic", reason)
        else:
            log.info("%s skipped: %s", name, reason)

    def _run_stage(self, name: str) -> bool:
        """Train one stage to its last epoch (True) or until ``stop_after_epochs`` (False)."""
        stage = self.cfg.stages[name]
        data = self.run_data.stages[name]
        resuming = self.progress["stage"] == name and self.progress["epoch"] > 0
        if not resuming:
            self._start_stage(name)
        # fused: one kernel over all parameters (CPU and CUDA); 3x faster than the per-tensor loop here.
        optimizer = torch.optim.Adam(self.model.parameters(), lr=stage.lr, betas=tuple(self.cfg.optim.betas),
                                     weight_decay=self.cfg.optim.weight_decay, fused=True)
        scaler = torch.amp.GradScaler("cuda") if self.amp and self.device.type == "cuda" else None
        if resuming:
            optimizer.load_state_dict(self.resumed.optimizer)
            if scaler is not None and self.resumed.scaler:
                scaler.load_state_dict(self.resumed.scaler)
        log.info("%s: %d train / %d validation trajectories, %d epochs, lr %g", name, len(data.train),
                 len(data.val), stage.epochs, stage.lr)
        rates = []
        for epoch in range(self.progress["epoch"], stage.epochs):
            if self.cfg.stop_after_epochs is not None and self.epochs_run >= self.cfg.stop_after_epochs:
                log.info("stop_after_epochs=%d reached in %s; re-run the same command to continue", self.epochs_run, name)
                self.results[name] = {"status": f"stopped after epoch {epoch} (resumable)", "best_val": None}
                return False
            rates.append(self._epoch(name, epoch, data.train, data.val, optimizer, scaler))
            self.epochs_run += 1
        check_in_sync(self.model, self.info, self.device)
        self.progress.update(stage_done=True, completed_stages=[*self.progress["completed_stages"], name])
        self._save(LAST_NAME, optimizer, scaler)
        self.results[name] = {"status": "done", "epochs": stage.epochs, "best_val": self.progress["best_val"],
                              "train_trajectories": len(data.train), "val_trajectories": len(data.val),
                              "best_epoch": self.progress["best_epoch"],
                              "windows_per_s": sum(rates) / len(rates) if rates else None}
        return True

    def _start_stage(self, name: str) -> None:
        """Fresh stage: reset progress; fine-tuning starts from the best pre-trained weights."""
        pretrained = self.ckpt_dir / PRETRAIN_NAME
        if name == "finetune" and "pretrain" in self.progress["completed_stages"]:
            self.model.load_state_dict(read_checkpoint(pretrained, self.device).model)
            log.info("finetune: starting from %s", pretrained)
        self.progress.update(stage=name, epoch=0, stage_done=False, best_val=None, best_epoch=-1)

    # ---- one epoch ----------------------------------------------------------------------------

    def _epoch(self, name: str, epoch: int, train_refs: tuple[TrajectoryRef, ...], val_refs: tuple[TrajectoryRef, ...],
               optimizer: torch.optim.Optimizer, scaler: Optional[torch.amp.GradScaler]) -> float:
        d, info = self.cfg.data, self.info
        plan = plan_epoch(train_refs, self.window_spec, epoch=epoch, seed=self.cfg.seed, stride=d.train_stride,
                          shuffle=True, world_size=info.world_size, workers=d.workers, batch_size=d.batch_size,
                          drop_last=True)
        if plan.steps == 0:
            log.warning("%s epoch %d: fewer windows than one batch per loader worker; nothing to train on", name, epoch)
        stream = WindowStream(plan, info.rank, self.window_spec, self.normaliser, d.shuffle_pool, self.cfg.seed, epoch,
                              run_length=d.run_length, drop_last=True, cache=self.frame_cache)
        loader = make_loader(stream, self._loader_workers(stream), self.device.type == "cuda", d.prefetch_batches)
        windows_per_step = d.batch_size * info.world_size

        def on_step(_: int, terms: Any) -> None:
            self.progress["global_step"] += 1
            self.progress["windows_seen"] = self.progress.get("windows_seen", 0) + windows_per_step
            if self.progress["global_step"] % self.cfg.log_every == 0:
                ld = float(terms.depth.detach())
                self.metrics.step(name, self.progress["global_step"], self.progress["windows_seen"],
                                  {"loss": float(terms.total.detach()), "lv": float(terms.velocity.detach()),
                                   "ld": ld, "k_ld": self.params.k * ld})

        desc = f"{name} {epoch + 1}/{self.cfg.stages[name].epochs}"
        local, seconds = train_epoch(
            self.net, loader, plan.steps, optimizer, scaler, self.params, self.device, self.amp,
            self.cfg.optim.grad_clip_norm, desc, self.cfg.progress and info.is_main, on_step)
        train_totals = Totals.from_list(all_reduce_sum(local.as_list(), info, self.device))
        val_totals = self._validate(val_refs)
        return self._end_epoch(name, epoch, optimizer, scaler, train_totals, val_totals, seconds)

    def _loader_workers(self, stream: WindowStream) -> int:
        """``data.workers``, or 0 when ``data.in_process_when_cached`` and the frame cache holds every
        trajectory of the stream (the same batches in the same order either way)."""
        d = self.cfg.data
        if d.workers and d.in_process_when_cached and stream.cached():
            if not self._said_in_process:
                log.info("every trajectory of this epoch is in the frame cache: read in the training process, "
                         "without loader workers (data.in_process_when_cached=false keeps %d)", d.workers)
                self._said_in_process = True
            return 0
        return d.workers

    def _validate(self, val_refs: tuple[TrajectoryRef, ...]) -> Totals:
        d, info = self.cfg.data, self.info
        plan = plan_epoch(val_refs, self.window_spec, epoch=0, seed=self.cfg.seed, stride=d.val_stride, shuffle=False,
                          world_size=info.world_size, workers=d.workers, batch_size=d.batch_size, drop_last=False)
        stream = WindowStream(plan, info.rank, self.window_spec, self.normaliser, 0, self.cfg.seed, 0, drop_last=False,
                              cache=self.frame_cache)
        loader = make_loader(stream, self._loader_workers(stream), self.device.type == "cuda", d.prefetch_batches)
        local = validate(self.model, loader, self.params, self.device, self.amp)
        return Totals.from_list(all_reduce_sum(local.as_list(), info, self.device))

    def _end_epoch(self, name: str, epoch: int, optimizer: torch.optim.Optimizer, scaler: Any, train_t: Totals,
                   val_t: Totals, seconds: float) -> float:
        (tl, tlv, tld), (vl, vlv, vld) = train_t.means(), val_t.means()
        rate = train_t.windows / seconds if seconds > 0 else 0.0
        self.progress["epoch"] = epoch + 1
        if val_t.windows:
            best = self.progress["best_val"]
            improved = best is None or not vl >= best  # NaN-safe: a NaN score never counts as better
            if improved:
                self.progress.update(best_val=float(vl), best_epoch=epoch)
        else:  # nothing to select with: the latest weights are kept, and no "best" value is claimed
            if epoch == 0 or self.progress["best_epoch"] < 0:
                log.warning("%s: no validation windows (data.val_fraction=%g of %d trajectories): keeping the latest "
                            "epoch's weights, best_val: null", name, self.cfg.data.val_fraction,
                            len(self.run_data.stages[name].train))
            improved = True
            self.progress.update(best_val=None, best_epoch=epoch)
        self.metrics.epoch({
            "stage": name, "epoch": epoch, "global_step": self.progress["global_step"],
            "windows_seen": self.progress["windows_seen"],
            "lr": optimizer.param_groups[0]["lr"], "train_loss": tl, "train_lv": tlv, "train_ld": tld,
            "val_loss": vl, "val_lv": vlv, "val_ld": vld, "train_windows": train_t.windows,
            "val_windows": val_t.windows, "train_s": round(seconds, 2), "windows_per_s": round(rate, 2)})
        log.info("%s epoch %d: train %.4f (Lv %.4f, LD %.5f), val %.4f (Lv %.4f, LD %.5f), %d windows, "
                 "%.1f windows/s%s", name, epoch, tl, tlv, tld, vl, vlv, vld, train_t.windows, rate,
                 " *best*" if improved and val_t.windows else "")
        self._save(LAST_NAME, optimizer, scaler)
        if improved:
            self._save(BEST_NAMES[name], None, None)
        return rate

    # ---- files --------------------------------------------------------------------------------

    def _checkpoint(self, optimizer: Optional[torch.optim.Optimizer], scaler: Any) -> Checkpoint:
        run = self.run_data
        inputs = PolicyInputs(
            frames=self.spec.frames, input_height_px=self.spec.in_height_px, input_width_px=self.spec.in_width_px,
            native_height_px=run.native_hw[0], native_width_px=run.native_hw[1], max_range_m=run.max_range_m,
            pool=self.window_spec.pool, pad_start=self.window_spec.pad_start, coordinates=self.window_spec.coordinates)
        return Checkpoint(
            model_spec=self.spec, model=self.model.state_dict(), inputs=inputs, normaliser=self.normaliser,
            config=OmegaConf.to_container(self.cfg, resolve=True), manifests=dict(run.manifests), seen=run.seen,
            progress={**self.progress, "completed_stages": list(self.progress["completed_stages"])},
            optimizer=optional_state(optimizer), scaler=optional_state(scaler), code_version=code_version())

    def _save(self, name: str, optimizer: Optional[torch.optim.Optimizer], scaler: Any) -> None:
        if self.info.is_main:
            save_checkpoint(self.ckpt_dir / name, self._checkpoint(optimizer, scaler))

    def _write_results(self, policy: Optional[Path]) -> None:
        results = {
            "policy": None if policy is None else str(policy), "finished": policy is not None,
            "stages": self.results, "data_hash": data_hash(self.run_data.manifests),
            "manifests": self.run_data.manifests, "normaliser": self.normaliser.to_dict(),
            "input_hw": list(self.run_data.input_hw), "frames": self.spec.frames, "depth_head": self.spec.depth_head,
            "parameters": count_parameters(self.model), "world_size": self.info.world_size,
        }
        (self.out_dir / RESULTS_NAME).write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
