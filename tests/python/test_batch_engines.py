"""The batch's engines: a worker process killed in the middle of a head (every head still done
exactly once, nothing partial left), the same batch on a Dask LocalCluster (local:2, processes)
giving the same bytes, and the driver's memory over a 10,000-row manifest."""

import json

import pytest

import blendcore as bc
from batch_heads import REFERENCE, SHAPES, identity_head, run_cli
from blendcore.batch.checksums import sha256
from blendcore.batch.worker import TEST_KILL_VARIABLE


@pytest.fixture(scope="module")
def heads(tmp_path_factory):
    folder = tmp_path_factory.mktemp("heads")
    for seed in (1, 2, 3):
        identity_head(folder / f"id{seed}.obj", seed)
    return folder


@pytest.fixture(scope="module")
def pool_run(heads, tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    return out, bc.batch(REFERENCE, heads, out, shapes=SHAPES, workers=2)


def assert_each_head_once(report, out, names):
    assert report.exit_code == 0, [r["error"] for r in report.rows]
    assert sorted(r["id"] for r in report.rows) == names  # one row per head
    assert all(r["status"] == "done" for r in report.rows)
    for row in report.rows:
        assert sha256(out / f"{row['id']}.glb") == row["output_sha256"]
        bc.read_blendshapes(out / f"{row['id']}.glb")  # complete and readable
    assert not list(out.glob(".*"))  # no temporary (partial) files
    lines = (out / "batch_report.jsonl").read_text().splitlines()
    assert sorted(json.loads(l)["id"] for l in lines) == names


def test_a_killed_pool_worker_loses_nothing(heads, pool_run, tmp_path, monkeypatch):
    marker = tmp_path / "killed"
    monkeypatch.setenv(TEST_KILL_VARIABLE, f"id2:{marker}")  # test-only: id2 kills its worker, once
    out = tmp_path / "out"
    report = bc.batch(REFERENCE, heads, out, shapes=SHAPES, workers=2)
    assert marker.is_file()  # the worker did die in the middle of id2 (its rig written, its row not returned)
    assert_each_head_once(report, out, ["id1", "id2", "id3"])
    assert report.summary["restarts"] >= 1
    # run again alone after the crash (charged only if it was alone when its worker died)
    assert {r["id"]: r["attempts"] for r in report.rows}["id2"] in (1, 2)
    pool_out, pool_report = pool_run
    for row in report.rows:
        assert (out / f"{row['id']}.glb").read_bytes() == (pool_out / f"{row['id']}.glb").read_bytes()


def test_a_head_that_always_kills_its_worker_fails_alone(heads, tmp_path, monkeypatch):
    monkeypatch.setenv(TEST_KILL_VARIABLE, "id1:")  # no marker: id1 kills its worker every time
    report = bc.batch(REFERENCE, heads, tmp_path / "out", shapes=SHAPES, workers=1, retries=1)
    rows = {r["id"]: r for r in report.rows}
    assert rows["id1"]["status"] == "failed" and "died 2 times" in rows["id1"]["error"]
    assert rows["id2"]["status"] == rows["id3"]["status"] == "done" and report.exit_code == 3




def _dask():
    return pytest.importorskip("distributed", reason="the Dask engine needs blendcore[dask]")


def test_dask_local_cluster_gives_the_same_bytes(heads, pool_run, tmp_path):
    _dask()
    out = tmp_path / "out"
    report = bc.batch(REFERENCE, heads, out, shapes=SHAPES, scheduler="local:2")
    assert "Dask LocalCluster of 2 workers" in report.summary["engine"]
    assert_each_head_once(report, out, ["id1", "id2", "id3"])
    assert {r["worker_preparations"] for r in report.rows} == {1}  # prepared once per worker
    pool_out, _ = pool_run
    for row in report.rows:
        assert (out / f"{row['id']}.glb").read_bytes() == (pool_out / f"{row['id']}.glb").read_bytes()


def _worker_settings():
    import os

    import dask

    return (os.environ.get("BLENDCORE_THREADS"), os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            dask.config.get("distributed.worker.profile.enabled"),
            [dask.config.get(key) for key in ("distributed.admin.tick.interval",
                                              "distributed.admin.system-monitor.interval",
                                              "distributed.admin.system-monitor.gil.enabled",
                                              "distributed.worker.memory.monitor-interval")])


def test_local_cluster_workers_run_heads_as_the_pool_does():
    # docs/performance.md: one thread of numerics per worker, glibc's own malloc trimming (Dask's
    # nanny sets MALLOC_TRIM_THRESHOLD_=65536: a transfer ran 1.9x slower), and no statistical
    # profiler taking its share of the cores (Dask's overhead at 2 workers +13.5 % with it), and
    # the timers that wake a worker's event loop (each wake-up takes the GIL from the head) slowed
    _dask()
    from blendcore.batch.engines import make_engine

    engine = make_engine("local:1")
    try:
        assert list(engine.client.run(_worker_settings).values()) == [("1", None, False, ["500ms", "2s", False, "1s"])]
        assert engine.client.run_on_scheduler(lambda dask_scheduler: "stealing" in dask_scheduler.extensions) is False
    finally:
        engine.close()


def test_a_killed_dask_worker_loses_nothing(heads, tmp_path, monkeypatch):
    _dask()
    marker = tmp_path / "killed"
    monkeypatch.setenv(TEST_KILL_VARIABLE, f"id1:{marker}")
    out = tmp_path / "out"
    result = run_cli("batch", REFERENCE, heads, "-o", out, "--shapes", ",".join(SHAPES), "--scheduler", "local:2")
    assert result.returncode == 0, result.stdout + result.stderr
    assert marker.is_file()
    report = json.loads((out / "batch_report.json").read_text())
    assert [r["id"] for r in report["rows"]] == ["id1", "id2", "id3"]
    assert all(r["status"] == "done" and sha256(r["output"]) == r["output_sha256"] for r in report["rows"])
    assert not list(out.glob(".*"))


def test_the_driver_streams_a_manifest_of_10000_heads(heads, tmp_path):
    manifest = tmp_path / "heads.csv"
    head = heads / "id1.obj"
    with open(manifest, "w") as f:
        f.write("head,id,units\n")
        for i in range(10_000):
            f.write(f"{head},head{i:05d},cm\n")
    out = tmp_path / "out"
    result = run_cli("batch", REFERENCE, manifest, "-o", out, "--dry-run", "--workers", "2")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "batch_report.json").read_text())["summary"]
    assert summary["checked"] == 10_000 and summary["failed"] == 0
    # the bound for the driver (the workers are other processes); a figure, not a time
    assert summary["driver_peak_rss_mb"] <= 200, summary["driver_peak_rss_mb"]
