"""mano-hands import-params and fit-keypoints, run as subprocesses like a user would."""

import json

import numpy as np
import pytest

import mano_core as mc
from test_cli import right_file, run  # noqa: F401 (a fixture)


def h2o_folder(tmp_path, rng):
    folder = tmp_path / "hand_pose_MANO"
    folder.mkdir()
    for i in range(3):
        row = []
        for _ in range(2):
            row += [1.0, *rng.normal(scale=0.1, size=3), *rng.normal(scale=0.3, size=48),
                    *rng.normal(size=10)]
        np.savetxt(folder / f"{i:06d}.txt", np.array(row)[None])
    return folder


def test_import_params_writes_both_hands(tmp_path, right_file):
    folder = h2o_folder(tmp_path, np.random.default_rng(0))
    out = tmp_path / "params.npz"
    r = run("import-params", folder, "--profile", "h2o", "--model", right_file, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "right hand: 3 frames" in r.stdout and "left hand: 3 frames" in r.stdout
    assert "flat_hand_mean=True" in r.stdout and f"wrote {out}" in r.stdout
    written = mc.read_params_file(out)
    direct = mc.read_params(folder, "h2o", model=right_file)
    for side in ("right", "left"):
        assert np.array_equal(written[side].hand_pose, direct[side].hand_pose)
        assert np.array_equal(written[side].transl, direct[side].transl)


def test_import_params_options_and_betas_file(tmp_path, right_file):
    rng = np.random.default_rng(1)
    pose = np.concatenate([rng.normal(size=(2, 3)), rng.normal(size=(2, 12)) * 0.3], 1)
    np.savez(tmp_path / "p.npz", pose_coeffs=pose, trans=np.zeros((2, 3)))
    r = run("import-params", tmp_path / "p.npz", "--profile", "manopth", "--model", right_file,
            "--option", "ncomps=12", "--option", "center_idx=9", "--side", "left",
            "--out", tmp_path / "o.npz")
    assert r.returncode == 0, r.stderr
    assert "left hand: 2 frames" in r.stdout and "centred on joint 9" in r.stdout
    expected = mc.read_params(tmp_path / "p.npz", "manopth", model=right_file, ncomps=12,
                              center_idx=9, side="left")["left"]
    assert np.array_equal(mc.read_params_file(tmp_path / "o.npz")["left"].transl, expected.transl)


@pytest.mark.parametrize("args, message", [
    (["--profile", "arctic", "--camera", "opencv"], "takes no option"),
    (["--profile", "smplx", "--option", "ncomps=3"], "takes no option"),
    (["--profile", "ho3d"], "refusing to load posix.system"),
])
def test_import_params_errors(tmp_path, args, message):
    evil = tmp_path / "0000.pkl"
    marker = tmp_path / "ran"
    evil.write_bytes(b"cposix\nsystem\n(S'touch %s'\ntR." % str(marker).encode())
    out = tmp_path / "o.npz"
    r = run("import-params", evil, *args, "--out", out)
    assert r.returncode == 1 and message in r.stderr and r.stderr.startswith("mano-hands: error")
    assert not out.exists() and not marker.exists()
    r = run("import-params", evil, "--profile", "nope", "--out", out)
    assert r.returncode == 2


def test_fit_keypoints_from_npy_json_and_csv(tmp_path):
    m = mc.default_model()
    rng = np.random.default_rng(2)
    pose = m.pose_from_pca(rng.normal(size=(3, 45)) * (0.9 * 0.85 ** np.arange(45)))
    kp = m.forward(np.zeros(10), pose, rng.normal(size=(3, 3))).keypoints
    np.save(tmp_path / "kp.npy", kp)
    order = [mc.naming.KEYPOINT_NAMES.index(n) for n in mc.keypoints.KEYPOINT_ORDERS["mediapipe"]]
    frames = [{"world_landmarks": [{"x": x, "y": y, "z": z} for x, y, z in f[order]]} for f in kp]
    (tmp_path / "kp.json").write_text(json.dumps(frames))
    (tmp_path / "kp.csv").write_text("header\n" + "\n".join(
        ",".join(f"{v:.17g}" for v in f.ravel() * 1000) for f in kp))
    results = {}
    for name, extra in [("kp.npy", []), ("kp.json", ["--order", "mediapipe"]),
                        ("kp.csv", ["--scale", "0.001"])]:
        out = tmp_path / (name + ".npz")
        r = run("fit-keypoints", tmp_path / name, *extra, "--no-shape", "--out", out)
        assert r.returncode == 0, r.stderr
        assert "right hand: 3 frames fitted" in r.stdout and "mean 0.0" in r.stdout
        results[name] = mc.read_params_file(out)["right"]
    for name in ("kp.json", "kp.csv"):
        assert np.abs(results[name].hand_pose - results["kp.npy"].hand_pose).max() < 1e-6


def test_fit_keypoints_left_and_bad_files(tmp_path):
    left = mc.mirror(mc.default_model())
    kp = left.forward(np.zeros(10), np.zeros(45)).keypoints
    np.save(tmp_path / "kp.npy", kp)
    r = run("fit-keypoints", tmp_path / "kp.npy", "--side", "left", "--no-shape",
            "--out", tmp_path / "l.npz")
    assert r.returncode == 0, r.stderr
    assert mc.read_params_file(tmp_path / "l.npz")["left"].side == "left"
    np.save(tmp_path / "bad.npy", np.zeros((4, 20, 3)))
    r = run("fit-keypoints", tmp_path / "bad.npy", "--out", tmp_path / "b.npz")
    assert r.returncode == 1 and "expected (21, 3) or (T, 21, 3)" in r.stderr
    r = run("fit-keypoints", tmp_path / "missing.npy", "--out", tmp_path / "b.npz")
    assert r.returncode == 1 and "not found" in r.stderr
