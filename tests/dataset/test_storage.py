"""Shards read by pyarrow's own reader, mc.read_dataset, atomic shard writes, the manifest, bad
command lines refused before any work, and the extra kept off ``import mano_core``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

import mano_core as mc
from mano_core import cli
from mano_core.dataset import run, shards


def settings(**kw):
    kw.setdefault("render", False)
    return run.make_settings(kw.pop("n", 10), **kw)


def test_shard_read_by_pyarrow_matches_the_labels(tmp_path):
    st = settings(n=7, sides=("right", "left"), shard_size=7, vertices=True)
    w = run.Worker(st, str(tmp_path))
    w.shard(0)
    table = pq.read_table(tmp_path / "shard-000000.parquet")  # pyarrow alone, no project code
    assert table.num_rows == 7
    lab = w.maker(np.arange(7))
    assert table.column("index").to_pylist() == list(range(7))
    kp = np.array(table.column("left_keypoints_2d").to_pylist())
    assert kp.shape == (7, 21, 2) and np.array_equal(kp, lab.hands["left"].keypoints_2d)
    ext = np.array(table.column("extrinsics").to_pylist())
    assert np.array_equal(ext, lab.extrinsics)
    verts = np.array(table.column("right_vertices").to_pylist(), dtype=np.float32)
    assert np.array_equal(verts, lab.hands["right"].vertices)
    vis = np.array(table.column("right_visible").to_pylist())
    assert vis.dtype == bool and np.array_equal(vis, lab.hands["right"].in_frame)


def test_read_dataset_gives_samples_in_index_order(tmp_path):
    st = settings(n=9, shard_size=4)
    run.prepare_output(tmp_path, st, resume=False)
    w = run.Worker(st, str(tmp_path))
    for k in (2, 0, 1):
        w.shard(k)
    samples = list(mc.read_dataset(tmp_path))
    assert [s["index"] for s in samples] == list(range(9))
    lab = w.maker(np.arange(9))
    model = mc.default_model("right")
    for s in samples:
        i = s["index"]
        p = s["params"]["right"]
        assert set(p) == {"betas", "hand_pose", "global_orient", "transl"}
        assert np.array_equal(s["keypoints_3d"]["right"], lab.hands["right"].keypoints_3d[i])
        assert s["K"].shape == (3, 3) and s["extrinsics"].shape == (4, 4)
        out = model.forward(**p)  # the world-frame parameters pose the hand
        world = np.linalg.inv(s["extrinsics"]) @ np.c_[s["keypoints_3d"]["right"][:16],
                                                       np.ones(16)].T
        assert np.abs(world[:3].T - out.joints).max() < 2e-6
        assert "image" not in s


def test_incomplete_or_foreign_folders_are_refused_by_the_reader(tmp_path):
    st = settings(n=9, shard_size=4)
    run.prepare_output(tmp_path, st, resume=False)
    with pytest.raises(ValueError, match="3 of 3 shards missing"):
        mc.read_dataset(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="not a mano-hands-dataset manifest"):
        mc.read_dataset(tmp_path)
    with pytest.raises(FileNotFoundError):
        mc.read_dataset(tmp_path / "nothing")


def test_a_failed_shard_write_leaves_no_file(tmp_path, monkeypatch):
    st = settings(n=5, shard_size=5)
    w = run.Worker(st, str(tmp_path))

    def broken(table, where, **kw):
        open(where, "wb").write(b"PAR1 half")
        raise OSError("disk full")
    monkeypatch.setattr(shards.pq, "write_table", broken)
    with pytest.raises(OSError, match="disk full"):
        w.shard(0)
    assert list(tmp_path.iterdir()) == []


def test_depth_png_round_trip_and_range():
    d = np.array([[0.0, np.inf], [0.31234, 6.5]])
    back = shards.decode_depth(shards.encode_depth(d))
    assert back[0, 0] == 0 and back[0, 1] == 0
    assert abs(back[1, 0] - 0.31234) <= shards.DEPTH_SCALE / 2 + 1e-12
    with pytest.raises(ValueError, match="16-bit"):
        shards.encode_depth(np.full((2, 2), 7.0))


def _cli(args, capsys):
    code = cli.main(["dataset", *args])
    return code, capsys.readouterr().err


def test_bad_command_lines_fail_before_any_work(tmp_path, capsys):
    out = tmp_path / "d"
    code, err = _cli(["--n", "0", "--out", str(out), "--no-render"], capsys)
    assert code == 2 and "--n: the number of samples must be positive" in err
    code, err = _cli(["--n", "-3", "--out", str(out), "--no-render"], capsys)
    assert code == 2 and "positive" in err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, err = _cli(["--n", "3", "--out", str(blocker / "d"), "--no-render"], capsys)
    assert code == 2 and "is a file, not a folder" in err
    code, err = _cli(["--n", "3", "--out", str(out), "--model", str(tmp_path / "no.pkl")], capsys)
    assert code == 2 and "no such file" in err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    code, err = _cli(["--n", "3", "--out", str(out), "--poses", str(bad)], capsys)
    assert code == 2 and "--poses" in err
    with pytest.raises(SystemExit) as e:
        cli.main(["dataset", "--n", "3", "--out", str(out), "--colour", "red"])
    assert e.value.code == 2
    assert not out.exists()


def test_a_folder_of_another_dataset_is_refused_unless_resumed_with_its_settings(tmp_path,
                                                                                   capsys):
    st = settings(n=6, shard_size=3, seed=1)
    run.prepare_output(tmp_path, st, resume=False, command=["test"])
    before = (tmp_path / "manifest.json").read_bytes()
    code, err = _cli(["--n", "6", "--shard-size", "3", "--seed", "2", "--no-render",
                      "--out", str(tmp_path), "--resume"], capsys)
    assert code == 2 and "holds another dataset (settings differ in: seed)" in err
    code, err = _cli(["--n", "6", "--shard-size", "3", "--seed", "1", "--no-render",
                      "--out", str(tmp_path)], capsys)
    assert code == 2 and "pass --resume" in err
    assert (tmp_path / "manifest.json").read_bytes() == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("mine")
    code, err = _cli(["--n", "6", "--no-render", "--out", str(tmp_path / "other")], capsys)
    assert code == 2 and "not empty" in err


def test_manifest_states_counts_conventions_and_command(tmp_path):
    st = settings(n=6, shard_size=4)
    run.prepare_output(tmp_path, st, resume=False, command=["mano-hands", "dataset", "--n", "6"])
    m = shards.read_manifest(tmp_path)
    assert m["counts"] == {"samples": 6, "shards": 2, "finished_shards": 0,
                           "hands_per_sample": 1}
    assert m["complete"] is False and m["command"][:2] == ["mano-hands", "dataset"]
    c = m["conventions"]
    assert c["keypoint_order"][16:] == ["thumb_tip", "index_tip", "middle_tip", "ring_tip",
                                        "pinky_tip"]
    assert "OpenCV" in c["camera"] and c["mask"]["2"] == "left hand"
    assert m["model"] == "bundled synthetic hand"


def test_import_mano_core_needs_no_extra_and_read_dataset_names_it():
    code = ("import sys; sys.modules['pyarrow'] = None; import mano_core as mc; "
            "print(sorted(m for m in ('pyarrow', 'ray', 'bpy', 'tqdm', 'PIL') "
            "if sys.modules.get(m) is not None)); "
            "import mano_core.dataset.labels, mano_core.dataset.sampling\n"
            "try:\n    mc.read_dataset('x')\nexcept ImportError as e:\n    print(e)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    first, second = r.stdout.strip().splitlines()
    assert first == "[]"
    assert "needs the 'dataset' extra: pip install 'mano-hands[dataset]'" in second
