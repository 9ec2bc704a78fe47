"""``executor=ray`` on a local 2-CPU Ray instance: the local executor's bytes, retries, clear errors.

Runs go through the real ``run_factory`` with its executor swapped for :func:`run_ray` (the
pipeline's hook is ``run_local(spec, units, partial_dir, workers)``), so the units, the world and
the assembly are exactly those of a local run. One Ray instance serves the whole module.
"""

from __future__ import annotations

import hashlib
import logging
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import factory.run.pipeline
from common.errors import ConfigError
from factory.config import RayConfig, validate_executor_config
from factory.dataset.manifest import MANIFEST_NAME
from factory.run.executors import UnitFailed
from factory.run.executors_ray import (
    FAIL_ENV,
    Fault,
    check_reachable,
    import_ray,
    pack_static,
    parse_faults,
    run_ray,
    unpack_static,
)
from factory.run.pipeline import run_factory
from tests.factory.conftest import TINY_CAMERA, compose_factory

HOTEL5 = ["+scene=hotel", "select.max_pedestrians=5", "unit_size=2"]  # 3 units of 2, 2 and 1 pedestrians


def _digests(out_dir: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out_dir.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def ray_instance() -> Iterator[object]:
    ray = pytest.importorskip("ray")
    with pytest.MonkeyPatch.context() as env:
        env.setenv("RAY_USAGE_STATS_ENABLED", "0")
        ray.init(num_cpus=2, include_dashboard=False)
        try:
            yield ray
        finally:
            ray.shutdown()


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory) -> dict[str, str]:
    """Digests of every file of the slice written by the local executor (one process)."""
    out = tmp_path_factory.mktemp("local") / "ds"
    run_factory(compose_factory([*TINY_CAMERA, *HOTEL5, f"out_dir={out}", "progress=false", "workers=1"]))
    return _digests(out)


def _run_on_ray(out: Path, monkeypatch: pytest.MonkeyPatch, ray_cfg: RayConfig):
    monkeypatch.setattr(factory.run.pipeline, "run_local",
                        lambda spec, units, partial_dir, workers: run_ray(spec, units, partial_dir, ray_cfg))
    return run_factory(compose_factory([*TINY_CAMERA, *HOTEL5, f"out_dir={out}", "progress=false"]))


def test_ray_writes_the_local_executors_bytes(ray_instance, local_reference, tmp_path, monkeypatch, caplog) -> None:
    caplog.set_level(logging.INFO, logger="factory.run.executors_ray")
    report = _run_on_ray(tmp_path / "ds", monkeypatch, RayConfig())
    assert report.state == "written" and report.pedestrians == 5
    assert _digests(report.out_dir) == local_reference
    assert "ray: 2 render actors for 3 units" in caplog.text
    assert "ray: 3/3 units" in caplog.text


def test_failed_units_are_retried_and_the_dataset_completes(
    ray_instance, local_reference, tmp_path, monkeypatch, caplog
) -> None:
    monkeypatch.setenv(FAIL_ENV, "0:exit,1:raise")  # unit 0 kills its actor, unit 1 raises; once each
    report = _run_on_ray(tmp_path / "ds", monkeypatch, RayConfig(max_retries=1))
    assert _digests(report.out_dir) == local_reference
    retries = sorted(r.getMessage() for r in caplog.records if "retrying" in r.getMessage())
    assert len(retries) == 2, retries
    assert "unit 0 " in retries[0] and "ActorDied" in retries[0], retries[0]
    assert "unit 1 " in retries[1] and "RuntimeError: injected failure of unit 1" in retries[1], retries[1]


def test_unit_failing_every_attempt_names_the_unit(ray_instance, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(FAIL_ENV, "2:raise:9")
    with pytest.raises(UnitFailed, match=r"unit 2 \(1 pedestrians: .*\) failed after 2 attempt\(s\): RuntimeError: "
                                         r"injected failure of unit 2") as failure:
        _run_on_ray(tmp_path / "ds", monkeypatch, RayConfig(max_retries=1))
    assert "\n" not in str(failure.value)
    assert not (tmp_path / "ds" / MANIFEST_NAME).exists()


def test_static_files_published_on_another_node_are_the_same_and_load(tmp_path) -> None:
    import pybullet as pb

    from common.paths import resolve_data_root
    from common.quiet import quiet_fds
    from factory.scene.load import load_scene

    cfg = compose_factory(["+scene=hotel"])
    scene = load_scene(cfg.scene, resolve_data_root(cfg.data_root))
    node_cache = tmp_path / "node-cache"  # an empty cache, as on a fresh worker node
    urdf = unpack_static(pack_static(scene.map_urdf), node_cache)
    assert urdf.parent.parent.parent == node_cache and urdf.name == scene.map_urdf.name
    original = {p.name: p.read_bytes() for p in scene.map_urdf.parent.iterdir()}
    assert len(original) > 1 and {p.name: p.read_bytes() for p in urdf.parent.iterdir()} == original  # URDF + meshes
    assert unpack_static(pack_static(scene.map_urdf), node_cache) == urdf  # a second actor reuses the copy
    client = pb.connect(pb.DIRECT)
    try:
        with quiet_fds():
            body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)
            meshes = {Path(shape[4].decode()) for shape in pb.getVisualShapeData(body, physicsClientId=client)
                      if shape[2] == pb.GEOM_MESH}
        assert meshes == {urdf.parent / name for name in original if name.endswith(".obj")}  # read from the copy
    finally:
        pb.disconnect(client)


def test_missing_ray_says_how_to_install_it(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` sees when Ray is not installed
    with pytest.raises(ConfigError, match=r"'executor'.*pip install '\.\[ray\]'"):
        import_ray()


def test_bad_settings_name_the_key() -> None:
    from dataclasses import asdict

    from omegaconf import OmegaConf

    cfg = OmegaConf.create({"executor": "ray", "ray": asdict(RayConfig(address="auto", num_cpus=2))})
    with pytest.raises(ConfigError, match="ray.num_cpus"):
        validate_executor_config(cfg)
    cfg.executor = "dask"
    with pytest.raises(ConfigError, match="executor"):
        validate_executor_config(cfg)
    cfg.executor, cfg.ray.num_cpus, cfg.ray.max_retries = "ray", None, -1
    with pytest.raises(ConfigError, match="ray.max_retries"):
        validate_executor_config(cfg)


def test_unreachable_cluster_fails_fast_naming_the_address() -> None:
    import socket

    with socket.socket() as probe:  # a port nothing listens on: bound, never listening
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        with pytest.raises(ConfigError, match=rf"ray.address.*no Ray cluster answers at 127.0.0.1:{port}"):
            check_reachable(f"127.0.0.1:{port}")
        with pytest.raises(ConfigError, match="ray.address"):
            check_reachable(f"ray://127.0.0.1:{port}")


def test_fault_hook_parses_and_rejects() -> None:
    assert parse_faults("3:raise, 5:exit:2") == {3: Fault("raise", 1), 5: Fault("exit", 2)}
    assert parse_faults("") == {}
    for bad in ("3", "x:raise", "3:explode", "3:raise:1:2"):
        with pytest.raises(ConfigError, match=FAIL_ENV):
            parse_faults(bad)
