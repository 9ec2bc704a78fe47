"""``executor=ray``: render work units on a pool of Ray actors, locally or across a cluster.

Same contract as :func:`factory.run.executors.run_local`: yields ``(unit, record)`` as units finish,
and the bytes written are the local executor's (the same :class:`~factory.run.render_unit.UnitRenderer`
renders each unit). Each actor reserves ``ray.cpus_per_actor`` CPUs and builds one PyBullet world
the first time it is used, then renders unit after unit with it (build once, reuse).

Worker nodes need no shared file system: the scene's map and ground URDFs (with their meshes)
travel with the world spec and each actor publishes them into its own node's cache
(:func:`pack_static` / :func:`unpack_static`); actors render into a scratch directory and return
the unit's tar and record bytes, which this process commits into ``out_dir/.partial/`` (tar
first, record last, as the local executor does). Only this process ever writes into ``out_dir``,
so a run that dies leaves no actor writing into its ``.partial/`` (Ray kills a job's actors when
its driver goes).

Failures: a unit whose task raises, or whose actor dies (segfault, OOM kill, lost node), is retried
up to ``ray.max_retries`` times (a dead actor is replaced first); after that the run fails with
:class:`~factory.run.executors.UnitFailed` naming the unit and the last error.

Test hook: ``$SOCNAV_RAY_FAIL="<unit>:<raise|exit>[:<attempts>][,...]"`` makes the first
``attempts`` (default 1) attempts of that unit raise in the actor, or kill the actor's process.
"""

from __future__ import annotations

import logging
import os
import socket
import tempfile
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType
from typing import Any, Final, Optional

from common.errors import ConfigError
from common.paths import cache_dir
from factory.config import RayConfig, validate_ray_config
from factory.dataset.shards import write_atomic
from factory.run.executors import UnitFailed
from factory.run.render_unit import UnitRenderer, WorldSpec, unit_paths
from factory.run.units import WorkUnit, longest_first
from factory.scene.map_urdf import _publish as publish_files  # atomic, content-addressed cache write

log = logging.getLogger(__name__)
FAIL_ENV: Final = "SOCNAV_RAY_FAIL"  # test hook (module docstring)
FAULT_MODES: Final = ("raise", "exit")
PROGRESS_STEPS: Final = 10  # progress log lines per run (the pipeline's tqdm bar shows every unit)
_CONNECT_TIMEOUT_S: Final = 5.0  # TCP check of a cluster address (a live GCS answers at once)
_CLOSE_TIMEOUT_S: Final = 30.0  # actors that take longer to close their world are killed
_CANCEL_TIMEOUT_S: Final = 5.0  # cancelled units that take longer to stop are killed with their actor


@dataclass(frozen=True)
class Fault:
    """An injected failure: ``how`` (raise | exit) on the first ``attempts`` attempts of a unit."""

    how: str
    attempts: int = 1


def import_ray() -> ModuleType:
    """The ``ray`` module, or a ConfigError saying how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError("executor", f"executor=ray needs Ray ({exc}): pip install '.[ray]', or use executor=local") \
            from exc
    return ray


def parse_faults(text: str) -> dict[int, Fault]:
    """``"3:raise,5:exit:2"`` -> ``{3: Fault("raise", 1), 5: Fault("exit", 2)}`` (see :data:`FAIL_ENV`)."""
    faults: dict[int, Fault] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        fields = item.split(":")
        try:
            unit, how, attempts = int(fields[0]), fields[1], int(fields[2]) if len(fields) > 2 else 1
        except (IndexError, ValueError):
            raise ConfigError(f"${FAIL_ENV}", f"expected <unit>:<raise|exit>[:<attempts>], got {item!r}") from None
        if how not in FAULT_MODES or len(fields) > 3:
            raise ConfigError(f"${FAIL_ENV}", f"expected <unit>:<raise|exit>[:<attempts>], got {item!r}")
        faults[unit] = Fault(how, attempts)
    return faults


@dataclass(frozen=True)
class StaticFiles:
    """A cached URDF and the files beside it (its meshes), to publish on another node.

    Attributes:
        kind: cache subdirectory (``map_urdf`` | ``ground_urdf``).
        key: the directory's name (digest of what was built into it).
        name: the URDF's file name.
        files: file name -> text, for every file of the directory.
    """

    kind: str
    key: str
    name: str
    files: dict[str, str]


def pack_static(urdf: Path) -> StaticFiles:
    """The files of ``<cache>/<kind>/<key>/<urdf>`` (as :mod:`factory.scene.map_urdf` lays them out)."""
    folder = urdf.parent
    files = {path.name: path.read_text() for path in sorted(folder.iterdir()) if path.is_file()}
    return StaticFiles(kind=folder.parent.name, key=folder.name, name=urdf.name, files=files)


def unpack_static(static: StaticFiles, cache_root: Path) -> Path:
    """Publish ``static`` under ``cache_root`` (kept if already there); returns the URDF's path."""
    return publish_files(cache_root / static.kind / static.key, static.files) / static.name


class UnitActor:
    """Body of a Ray actor: one :class:`UnitRenderer` (one PyBullet client) for its whole life.

    Args:
        spec: the world, its URDF paths as on the driver's machine.
        static: the map and ground URDF files, published into this node's cache first.
    """

    def __init__(self, spec: WorldSpec, static: tuple[StaticFiles, StaticFiles]) -> None:
        from common.logs import configure_worker_logging

        configure_worker_logging()
        root = cache_dir()
        local = replace(spec, map_urdf=unpack_static(static[0], root), ground_urdf=unpack_static(static[1], root))
        self.renderer = UnitRenderer(local)

    def run(self, unit: WorkUnit, fault: Optional[str]) -> tuple[dict[str, Any], bytes, bytes]:
        """Render ``unit`` in a scratch directory of this node.

        Returns:
            (record, the unit's tar bytes, its record file's bytes). ``fault``: test hook.
        """
        if fault == "exit":
            os._exit(1)
        if fault == "raise":
            raise RuntimeError(f"injected failure of unit {unit.index} (${FAIL_ENV})")
        with tempfile.TemporaryDirectory(prefix="socnav-ray-unit-") as scratch:
            record = self.renderer.run(unit, Path(scratch))
            tar_path, record_path = unit_paths(Path(scratch), unit.index)
            return record, tar_path.read_bytes(), record_path.read_bytes()

    def close(self) -> None:
        self.renderer.close()


def connect(ray: ModuleType, ray_cfg: RayConfig) -> bool:
    """Join the configured cluster or start a local instance; True if this call started Ray.

    An already initialised Ray (e.g. a test's shared instance) is reused as it is.
    """
    if ray.is_initialized():
        log.info("ray: reusing the initialised instance")
        return False
    runtime_env = dict(ray_cfg.runtime_env) or None  # ray.init: None = no runtime environment
    started = time.perf_counter()
    if ray_cfg.address is not None:
        check_reachable(ray_cfg.address)
    try:
        if ray_cfg.address is None:
            ray.init(num_cpus=ray_cfg.num_cpus, include_dashboard=ray_cfg.dashboard, runtime_env=runtime_env)
        else:
            ray.init(address=ray_cfg.address, runtime_env=runtime_env)
    except ConnectionError as exc:
        raise ConfigError("ray.address", f"cannot reach a Ray cluster at {ray_cfg.address!r}: {exc}") from exc
    resources = ray.cluster_resources()
    log.info("ray: %s with %g CPUs on %d node(s) in %.1f s",
             "local instance" if ray_cfg.address is None else f"cluster {ray_cfg.address}",
             resources.get("CPU", 0), len([n for n in ray.nodes() if n.get("Alive")]), time.perf_counter() - started)
    return True


def check_reachable(address: str) -> None:
    """Fail fast if nothing listens at the cluster's address (``ray.init`` would retry for minutes).

    ``auto`` is resolved as Ray does it (``$RAY_ADDRESS``, else the last cluster started on this
    node); finding no address at all is left to ``ray.init``, which says so at once.

    Raises:
        ConfigError: naming ``ray.address``, when a TCP connection to the address fails.
    """
    target = address.removeprefix("ray://")
    if target == "auto":
        try:
            from ray._private.services import canonicalize_bootstrap_address  # private: used if present

            target = canonicalize_bootstrap_address("auto") or ""
        except (ImportError, AttributeError, ValueError):
            return
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        hint = " (found by ray.address=auto: a stale $RAY_ADDRESS or /tmp/ray/ray_current_cluster?)" \
            if address == "auto" else ""
        raise ConfigError("ray.address", f"no Ray cluster answers at {target}{hint}: {exc}") from exc


def run_ray(
    spec: WorldSpec, units: Sequence[WorkUnit], partial_dir: Path, ray_cfg: RayConfig
) -> Iterator[tuple[WorkUnit, dict[str, Any]]]:
    """Yield ``(unit, record)`` for every unit, rendering them on Ray actors.

    Args:
        spec: the world every actor builds.
        units: units to render (each written to ``partial_dir`` before it is yielded).
        partial_dir: ``out_dir/.partial`` on this machine.
        ray_cfg: the ``ray`` settings.

    Raises:
        UnitFailed: a unit still failed after ``ray_cfg.max_retries`` retries.
        ConfigError: Ray is not installed, a ``ray.*`` value is bad, or the cluster is unreachable.
    """
    if not units:
        return
    validate_ray_config(ray_cfg)
    ray = import_ray()
    faults = parse_faults(os.environ.get(FAIL_ENV, ""))
    started_ray = connect(ray, ray_cfg)
    pool: Optional[_ActorPool] = None
    finished = False
    try:
        pool = _ActorPool(ray, spec, ray_cfg, len(units))
        yield from pool.render(units, partial_dir, faults, ray_cfg.max_retries)
        finished = True
    finally:
        if pool is not None:
            pool.close(graceful=finished)
        if started_ray:
            ray.shutdown()


class _ActorPool:
    """Actors in slots; a slot whose actor died gets a new one."""

    def __init__(self, ray: ModuleType, spec: WorldSpec, ray_cfg: RayConfig, n_units: int) -> None:
        self.ray = ray
        static = (pack_static(spec.map_urdf), pack_static(spec.ground_urdf))
        self.init_refs = (ray.put(spec), ray.put(static))  # stored once, fetched once per node
        self.actor_cls = ray.remote(num_cpus=ray_cfg.cpus_per_actor, max_restarts=0)(UnitActor)
        cpus = ray.cluster_resources().get("CPU", 1.0)
        wanted = ray_cfg.actors or max(1, int(cpus // ray_cfg.cpus_per_actor))
        self.actors = [self.actor_cls.remote(*self.init_refs) for _ in range(min(wanted, n_units))]
        self.in_flight: dict[Any, tuple[int, WorkUnit, int]] = {}  # task -> (slot, unit, attempt)
        log.info("ray: %d render actors for %d units (%g CPUs each)", len(self.actors), n_units,
                 ray_cfg.cpus_per_actor)

    def render(
        self, units: Sequence[WorkUnit], partial_dir: Path, faults: dict[int, Fault], max_retries: int
    ) -> Iterator[tuple[WorkUnit, dict[str, Any]]]:
        """Keep every actor busy until each unit is committed (see :func:`run_ray`)."""
        queue: deque[tuple[WorkUnit, int]] = deque((unit, 0) for unit in longest_first(units))
        idle = list(range(len(self.actors)))
        in_flight = self.in_flight
        progress = _Progress(units)
        while queue or in_flight:
            while idle and queue:
                slot, (unit, attempt) = idle.pop(), queue.popleft()
                fault = faults.get(unit.index)
                how = fault.how if fault is not None and attempt < fault.attempts else None
                in_flight[self.actors[slot].run.remote(unit, how)] = (slot, unit, attempt)
            (ref,), _ = self.ray.wait(list(in_flight), num_returns=1)
            slot, unit, attempt = in_flight.pop(ref)
            idle.append(slot)
            try:
                record, tar_bytes, record_bytes = self.ray.get(ref)
            except self.ray.exceptions.RayError as exc:
                problem = self._failure(slot, exc)
                if attempt >= max_retries:
                    raise UnitFailed(f"{unit.describe()} failed after {attempt + 1} attempt(s): {problem}") from exc
                log.warning("ray: %s failed (attempt %d of %d), retrying: %s", unit.describe(), attempt + 1,
                            max_retries + 1, problem)
                queue.appendleft((unit, attempt + 1))
                progress.retries += 1
                continue
            _commit(partial_dir, unit, tar_bytes, record_bytes)
            progress.done(unit)
            yield unit, record

    def _failure(self, slot: int, exc: Exception) -> str:
        """One line describing a failed attempt; a dead actor's slot gets a new actor."""
        if isinstance(exc, self.ray.exceptions.RayActorError):  # died, or never built its world
            self.ray.kill(self.actors[slot], no_restart=True)
            self.actors[slot] = self.actor_cls.remote(*self.init_refs)
            return _first_line(exc)
        cause = getattr(exc, "cause", None)  # RayTaskError: the task's own exception
        return _first_line(cause if isinstance(cause, BaseException) else exc)

    def close(self, graceful: bool) -> None:
        """Stop every actor; ``graceful`` (all done) lets each close its PyBullet client first.

        Otherwise units still in flight are cancelled first (their scratch directories removed).
        """
        try:
            if graceful:
                self.ray.get([actor.close.remote() for actor in self.actors], timeout=_CLOSE_TIMEOUT_S)
            elif self.in_flight:
                for ref in self.in_flight:
                    self.ray.cancel(ref)
                self.ray.wait(list(self.in_flight), num_returns=len(self.in_flight), timeout=_CANCEL_TIMEOUT_S)
        except (self.ray.exceptions.RayError, TimeoutError) as exc:
            log.debug("ray: closing actors: %s", exc)
        for actor in self.actors:
            self.ray.kill(actor, no_restart=True)


def _first_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return f"{type(error).__name__}: {lines[0] if lines else '(no message)'}"


def _commit(partial_dir: Path, unit: WorkUnit, tar_bytes: bytes, record_bytes: bytes) -> None:
    """The unit's tar, then its record (the done marker), each written atomically."""
    tar_path, record_path = unit_paths(partial_dir, unit.index)
    write_atomic(tar_path, tar_bytes)
    write_atomic(record_path, record_bytes)


class _Progress:
    """Logs units / frames done about :data:`PROGRESS_STEPS` times per run."""

    def __init__(self, units: Sequence[WorkUnit]) -> None:
        self.total_units, self.total_frames = len(units), sum(u.n_frames for u in units)
        self.units = self.frames = self.retries = 0
        self.every = max(1, self.total_units // PROGRESS_STEPS)
        self.started = time.perf_counter()

    def done(self, unit: WorkUnit) -> None:
        self.units += 1
        self.frames += unit.n_frames
        if self.units % self.every == 0 or self.units == self.total_units:
            elapsed = time.perf_counter() - self.started
            log.info("ray: %d/%d units, %d/%d frames (%.1f frames/s), %d retried", self.units, self.total_units,
                     self.frames, self.total_frames, self.frames / max(elapsed, 1e-9), self.retries)
