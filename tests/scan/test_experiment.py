"""The seed's experiment end to end, small: results.json complete, both plots written."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import mano_core as mc
from mano_core.scan.benchmark import Config, make_dataset

ROOT = Path(__file__).resolve().parents[2]


def test_small_experiment(tmp_path):
    out = tmp_path / "exp"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "seed_experiment.py"),
                        "--out", str(out), "--quick", "--k", "0,3", "--test-subjects", "1",
                        "--train-subjects", "3", "--seed", "7"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "results.json").read_text())
    assert set(res["models"]) == {"initial", "right_only", "augmented"}
    for name, m in res["models"].items():
        assert m["k"] == [0, 3]
        assert len(m["s2m_mm"]) == 2 and all(np.isfinite(m["s2m_mm"]))
        assert all(0 < v < 20 for v in m["s2m_mm"]), (name, m["s2m_mm"])
        assert len(m["s2m_mm_per_scan"]) == 2  # one test subject, both hands, one pose
        assert set(m["model_error_mm"]) == {"right", "left"}
        assert all(0 < v < 5 for v in m["model_error_mm"].values())
        assert mc.load(out / f"{name}.npz").num_verts == mc.default_model().num_verts
    ds = res["dataset"]
    assert ds["seed"] == 7 and ds["test_scans"] == 2 and ds["train_subjects"] == 3
    assert ds["test_scans_right"] == 1
    for png in ("fig2_mirroring.png", "fig3_training.png"):
        data = (out / png).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000


def test_dataset_deterministic_and_handed():
    cfg = Config(train_subjects=2, test_subjects=1, train_poses=2, test_poses=1, points=500)
    a, b = make_dataset(cfg), make_dataset(cfg)
    assert np.array_equal(a.train_right, b.train_right)
    assert all(np.array_equal(x, y) for x, y in zip(a.test_scans, b.test_scans))
    assert a.train_right.shape == a.train_left.shape == (4, a.faces.max() + 1, 3)
    # left hands are left-handed: the skeleton's triple product flips sign
    model = mc.default_model()
    j_right = model.J_regressor @ a.train_right[0]
    j_left = model.J_regressor @ a.train_left[0]

    def triple(j):
        return np.linalg.det(np.stack([j[1] - j[0], j[7] - j[0], j[13] - j[0]]))

    assert triple(j_right) > 0 > triple(j_left)
    # scans are point clouds in their own placement, not the meshes' vertices
    assert a.test_scans[0].shape == (500, 3)
    assert not np.isin(a.test_scans[0], a.test_meshes[0]).any()
