"""Ray end to end (local, one shared session): mesh-only and rendered datasets, a sample made
alone equal to the stored one, and resuming after a real run was killed."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

import mano_core as mc
from mano_core.dataset import run, shards

from ds_helpers import ROOT, kill_session, session_processes

pytestmark = pytest.mark.slow


def _same(a, b, skip=()):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a if k not in skip)
    return np.array_equal(a, b)


def same_rendered(a, b) -> None:
    """Labels, depth and mask identical; the image within OpenImageDenoise's jitter.

    The CPU denoiser is not bit-reproducible from one render to the next in a session (up to
    a few levels in a few pixels, measured here); undenoised Cycles renders are identical.
    """
    assert _same(a, b, skip=("image",))
    diff = np.abs(a["image"].astype(int) - b["image"])
    assert diff.mean() < 0.5 and diff.max() <= 24, (diff.mean(), diff.max())


def test_mesh_only_dataset_on_local_ray(ray_session, tmp_path):
    st = run.make_settings(23, sides=("right", "left"), render=False, shard_size=5, seed=9)
    summary = run.run(st, tmp_path, workers=2, progress=False, command=["test"])
    assert summary["samples"] == 23 and summary["shards"] == 5
    m = shards.read_manifest(tmp_path)
    assert m["complete"] and m["counts"]["finished_shards"] == 5
    samples = list(mc.read_dataset(tmp_path))
    assert [s["index"] for s in samples] == list(range(23))
    worker = run.Worker(st, str(tmp_path))
    for i in (0, 12, 22):
        assert _same(run.regenerate(st, i, worker), samples[i])


def test_rendered_dataset_and_a_sample_made_alone(ray_session, tmp_path):
    st = run.make_settings(4, sides=("right", "left"), render=True, resolution=48, samples=4,
                           shard_size=2, seed=5)
    run.run(st, tmp_path, workers=2, progress=False)
    samples = list(mc.read_dataset(tmp_path))
    assert len(samples) == 4
    s = samples[3]
    assert s["image"].shape == (48, 48, 3) and s["image"].dtype == np.uint8
    assert s["depth"].shape == (48, 48) and s["mask"].dtype == np.uint8
    assert set(np.unique(s["mask"])) <= {0, 1, 2} and (s["mask"] == 2).any()
    assert (s["depth"][s["mask"] == 0] == 0).all() and (s["depth"][s["mask"] > 0] > 0.1).all()
    alone = run.regenerate(st, 3)  # a new Blender session in this process, sample 3 only
    same_rendered(alone, s)


def test_resume_after_a_killed_run(ray_session, tmp_path):
    out = tmp_path / "d"
    args = ["--n", "40", "--out", str(out), "--shard-size", "4", "--workers", "1",
            "--resolution", "16", "--samples", "1", "--seed", "2", "--quiet"]
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "make_dataset.py"), *args],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(shards.finished_shards(out) if out.exists() else ()) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline, "no shard written in 120 s"
            time.sleep(0.05)
    finally:
        kill_session(proc.pid)  # the script, its Ray processes and its Blender worker
        proc.wait()
        proc.stderr.close()
    deadline = time.monotonic() + 10
    while session_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    done = shards.finished_shards(out)
    assert 2 <= len(done) < 10, done
    stamps = {k: os.stat(out / shards.shard_name(k)).st_mtime_ns for k in done}
    assert not shards.read_manifest(out)["complete"]
    with pytest.raises(ValueError, match="incomplete dataset"):
        mc.read_dataset(out)
    st = run.make_settings(40, render=True, resolution=16, samples=1, shard_size=4, seed=2)
    summary = run.run(st, out, resume=True, workers=2, progress=False)
    assert summary["skipped_shards"] == len(done) and summary["shards"] == 10 - len(done)
    assert {k: os.stat(out / shards.shard_name(k)).st_mtime_ns for k in done} == stamps
    assert shards.stale_temporaries(out) == []
    samples = list(mc.read_dataset(out))
    assert [s["index"] for s in samples] == list(range(40))
    worker = run.Worker(st, str(out))
    for i in (0, 39):
        same_rendered(run.regenerate(st, i, worker), samples[i])
