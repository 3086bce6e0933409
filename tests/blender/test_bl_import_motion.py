"""bpy.ops.mano.import_motion: motions of any profile keyed on rigged hands; the evaluated mesh
equals forward of the imported parameters at several frames, for both hands; bad files leave
the scene unchanged."""

import json

import numpy as np
import pytest

import mano_core as mc
from bl_helpers import datablock_counts, evaluated_vertices, hand_objects

TOL = 1e-6  # metres, as the rig's exactness test (measured ~1e-7 m)


def h2o_folder(tmp_path, rng, frames=5, missing_left=(2,)):
    """An H2O hand_pose_MANO folder: two hands, the left one missing in some frames."""
    folder = tmp_path / "hand_pose_MANO"
    folder.mkdir()
    for i in range(frames):
        row = []
        for side in ("left", "right"):
            valid = 0.0 if side == "left" and i in missing_left else 1.0
            row += [valid, *rng.normal(scale=0.05, size=3), *rng.normal(scale=0.4, size=48),
                    *rng.normal(size=10) * 0.5]
        np.savetxt(folder / f"{i:06d}.txt", np.array(row)[None])
    return folder


def check_frames(bpy, params, side, model, frame_start, frames):
    """Evaluated mesh of ``side`` at each row's frame equals forward of that row."""
    _, mesh_obj = hand_objects(bpy, side)
    b = params.betas if params.betas.ndim == 1 else params.betas.mean(0)
    rows = params.frames if params.frames is not None else np.arange(params.num_frames)
    errors = []
    for t in frames:
        bpy.context.scene.frame_set(int(frame_start + rows[t]))
        ref = params.model_for(model).forward(b, params.hand_pose[t], params.global_orient[t],
                                              params.transl[t]).vertices
        errors.append(np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max())
    return max(errors)


def test_two_hand_file_creates_both_hands(clean_scene, tmp_path):
    bpy = clean_scene
    folder = h2o_folder(tmp_path, np.random.default_rng(0))
    hands = mc.read_params(folder, "h2o")  # the bundled hand, as the operator uses
    res = bpy.ops.mano.import_motion(filepath=str(folder), profile="h2o", frame_start=10)
    assert res == {"FINISHED"}
    models = {s: mc.default_model(s) for s in ("right", "left")}
    for side in ("right", "left"):
        err = check_frames(bpy, hands[side], side, models[side], 10, range(hands[side].num_frames))
        print(f"{side}: max |blender - forward| = {err:.3g} m")
        assert err <= TOL
    assert list(hands["left"].frames) == [0, 1, 3, 4]  # the left hand's gap is kept in time
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (10, 14)


def test_target_hand_gets_the_motion(clean_scene, tmp_path):
    bpy = clean_scene
    rng = np.random.default_rng(1)
    p = mc.HandParams(rng.normal(size=10), rng.normal(scale=0.4, size=(6, 45)),
                      rng.normal(size=(6, 3)), rng.normal(scale=0.05, size=(6, 3)), "left")
    mc.write_params_file(tmp_path / "left.npz", p)
    assert bpy.ops.mano.add_hand(side="BOTH") == {"FINISHED"}
    res = bpy.ops.mano.import_motion(filepath=str(tmp_path / "left.npz"), target="MANO.L")
    assert res == {"FINISHED"}
    assert check_frames(bpy, p, "left", mc.default_model("left"), 1, [0, 3, 5]) <= TOL
    right, _ = hand_objects(bpy, "right")
    assert right.animation_data is None or right.animation_data.action is None
    with pytest.raises(RuntimeError, match="holds no right hand"):
        bpy.ops.mano.import_motion(filepath=str(tmp_path / "left.npz"), target="MANO.R")


@pytest.mark.parametrize("content", ["hostile", "garbage", "wrong profile", "missing"])
def test_bad_files_leave_the_scene_unchanged(clean_scene, tmp_path, content):
    bpy = clean_scene
    assert bpy.ops.mano.add_hand(side="RIGHT") == {"FINISHED"}
    arm, _ = hand_objects(bpy, "right")
    before = datablock_counts(bpy)
    scene = bpy.context.scene
    frame_range = (scene.frame_start, scene.frame_end)
    marker = tmp_path / "ran"
    path = tmp_path / "0000.pkl"
    profile = "ho3d"
    if content == "hostile":
        path.write_bytes(b"cposix\nsystem\n(S'touch %s'\ntR." % str(marker).encode())
    elif content == "garbage":
        path.write_bytes(b"\x80\x04not a pickle")
    elif content == "wrong profile":
        path = tmp_path / "mano.json"
        path.write_text(json.dumps({"13": {"1": {"right": None}}}))
        profile = "interhand"
    for target in ("", "MANO.R"):
        with pytest.raises(RuntimeError):
            bpy.ops.mano.import_motion(filepath=str(path), profile=profile, target=target)
        assert datablock_counts(bpy) == before
        assert (scene.frame_start, scene.frame_end) == frame_range
        assert arm.animation_data is None or arm.animation_data.action is None
    assert not marker.exists()


def test_library_profile_with_options(clean_scene, tmp_path, addon):
    bpy = clean_scene
    rng = np.random.default_rng(2)
    p = mc.HandParams(np.zeros(10), rng.normal(scale=0.4, size=(4, 45)), np.zeros((4, 3)),
                      np.zeros((4, 3)))
    np.savez(tmp_path / "m.npz", pose_coeffs=np.concatenate([p.global_orient, p.hand_pose], 1))
    assert bpy.ops.mano.import_motion(filepath=str(tmp_path / "m.npz"), profile="manopth",
                                      options="use_pca=false") == {"FINISHED"}
    arm, _ = hand_objects(bpy, "right")
    fcurves = addon.keyframes.action_fcurves(arm)
    assert fcurves and all(len(fc.keyframe_points) == 4 for fc in fcurves)
    assert check_frames(bpy, p, "right", mc.default_model(), 1, [1, 3]) <= TOL
    with pytest.raises(RuntimeError, match="takes no option"):
        bpy.ops.mano.import_motion(filepath=str(tmp_path / "m.npz"), profile="manopth",
                                   options="num_pca_comps=6")


def test_make_hands_takes_a_profile(tmp_path):
    """make_hands.py --poses FILE --profile NAME: the motion read by mano_core.read_params."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "scripts" / "make_hands.py"
    folder = h2o_folder(tmp_path, np.random.default_rng(3), frames=3, missing_left=())
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(script), "--poses", str(folder), "--profile", "h2o",
                        "--hands", "right", "--formats", "blend", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "right hand, 3 frames (h2o profile)" in r.stderr + r.stdout and (out / "hands.blend").is_file()
    bad = subprocess.run([sys.executable, str(script), "--poses", str(folder), "--profile",
                          "nope", "--formats", "blend", "--out", str(tmp_path / "o2")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "profile: expected one of" in bad.stderr
    assert not (tmp_path / "o2").exists()
