"""scripts/make_hands.py run as a user runs it (a subprocess with the bpy wheel, and the real
``blender -b`` binary when one is installed); its files read back independently."""

from __future__ import annotations

import importlib.util
import io
import os
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

import mano_core as mc
from export_support import DENSE_TOL, ROOT, SIDES, TOL, issues_text, make_motion, run_validator
from fbx_readback import import_fbx
from gltf_eval import GltfAsset, gltf_to_blender
from synth_hand import synthetic_hand

SCRIPT = ROOT / "scripts" / "make_hands.py"
FPS = 24  # the default scene's frame rate
MAX_FRAMES = 10_000  # make_hands.py's default --max-frames, as documented


def run_script(args, tmp_path, *, python=sys.executable, timeout=120):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender_user"))
    t0 = time.perf_counter()
    r = subprocess.run([python, str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                       env=env, timeout=timeout, cwd=tmp_path)
    return r, time.perf_counter() - t0


@pytest.fixture(scope="module")
def poses_file(tmp_path_factory):
    return make_motion(frames=6, seed=11).save(tmp_path_factory.mktemp("poses") / "poses.npz")


@pytest.mark.blender
def test_both_hands_with_poses_read_back(blender, tmp_path, poses_file):
    out = tmp_path / "out"
    r, wall = run_script(["--hands", "both", "--poses", poses_file, "--formats",
                          "glb,fbx,blend", "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    print(f"make_hands both hands glb+fbx+blend, 6 frames: {wall:.2f} s wall")
    assert sorted(p.name for p in out.iterdir()) == [
        "hand_left.fbx", "hand_left.glb", "hand_right.fbx", "hand_right.glb", "hands.blend"]
    assert "wrote" in r.stderr
    with blender.data.libraries.load(str(out / "hands.blend")) as (src, _dst):
        assert sorted(src.objects) == ["MANO.L", "MANO.R", "MANO_mesh.L", "MANO_mesh.R"]
        assert len(src.actions) == 2
    with np.load(poses_file) as d:
        betas, hp, go, tr = d["betas"], d["hand_pose"], d["global_orient"], d["transl"]
    for side in SIDES:
        path = out / f"hand_{side}.glb"
        report = run_validator(path)
        assert (report["issues"]["numErrors"], report["issues"]["numWarnings"]) == (0, 0), \
            issues_text(report)
        if side == "left":  # the left hand performs the mirror image of the motion
            hp_s, go_s, tr_s = mc.mirror_pose(hp), mc.mirror_pose(go), mc.mirror_points(tr)
        else:
            hp_s, go_s, tr_s = hp, go, tr
        ref = mc.default_model(side).forward(betas, hp_s, go_s, tr_s).vertices
        a = GltfAsset(path)
        err = max(np.abs(gltf_to_blender(a.evaluate(k / FPS)) - ref[k]).max()
                  for k in range(len(hp)))
        print(f"make_hands glb {side}: max error {err:.2e} m")
        assert err <= TOL
        fbx = import_fbx(out / f"hand_{side}.fbx", anim_offset=0.0)
        assert fbx.frame_range == (0, len(hp) - 1)
        err = np.abs(fbx.play(range(len(hp))) - ref).max()
        print(f"make_hands fbx {side}: max error {err:.2e} m")
        assert err <= TOL


@pytest.mark.blender
def test_demo_command(tmp_path):
    """``make demo``: both hands to glb and fbx (its speed is measured by bench_export.py)."""
    r, wall = run_script(["--hands", "both", "--formats", "glb,fbx", "--out", "out"], tmp_path)
    assert r.returncode == 0, r.stderr
    print(f"make demo (both hands, glb+fbx, Blender start included): {wall:.2f} s wall")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "hand_left.fbx", "hand_left.glb", "hand_right.fbx", "hand_right.glb"]


@pytest.mark.blender
def test_betas_override_fps_and_no_bake_shape(blender, tmp_path, poses_file):
    """``--betas`` replace the poses file's (logged), ``--fps 30`` times the frames, and
    ``--no-bake-shape`` keeps the template as the FBX rest mesh with the betas as weights."""
    betas = np.linspace(-1.5, 1.5, 10)
    out = tmp_path / "out"
    r, _ = run_script(["--hands", "right", "--poses", poses_file, "--betas", *betas,
                       "--fps", "30", "--no-bake-shape", "--formats", "glb,fbx", "--out", out],
                      tmp_path)
    assert r.returncode == 0, r.stderr
    assert "--betas replace the betas of the poses file" in r.stderr
    with np.load(poses_file) as d:
        assert np.abs(d["betas"] - betas).max() > 0.5
        model = mc.default_model("right")
        ref = model.forward(betas, d["hand_pose"], d["global_orient"], d["transl"]).vertices
    a = GltfAsset(out / "hand_right.glb")
    (chan,) = [c for c in a.channels() if c.path == "weights"]
    np.testing.assert_allclose(chan.times, np.arange(len(ref)) / 30.0, rtol=0, atol=1e-6)
    err = max(np.abs(gltf_to_blender(a.evaluate(k / 30.0)) - ref[k]).max()
              for k in range(len(ref)))
    print(f"make_hands --betas --fps 30 glb: max error {err:.2e} m")
    assert err <= TOL
    fbx = import_fbx(out / "hand_right.fbx", anim_offset=0.0)
    blocks = fbx.mesh.data.shape_keys.key_blocks
    basis = np.empty(3 * fbx.num_verts)
    blocks[0].data.foreach_get("co", basis)
    m = np.array(fbx.mesh.matrix_world)
    np.testing.assert_allclose(basis.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3], model.v_template,
                               atol=1e-6, rtol=0)
    np.testing.assert_allclose([blocks[mc.naming.beta_key(n)].value for n in range(10)], betas,
                               atol=1e-6)


@pytest.mark.blender
def test_dense_model_file_left_only(tmp_path, poses_file):
    """A right model file with dense weights: the left hand by mirroring, all influences."""
    model = mc.save(synthetic_hand(dense=True), tmp_path / "dense_right.npz")
    out = tmp_path / "out"
    r, _ = run_script(["--model", model, "--hands", "left", "--poses", poses_file,
                       "--formats", "glb", "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    assert [p.name for p in out.iterdir()] == ["hand_left.glb"]
    assert "more than 4 influences" in r.stderr
    with np.load(poses_file) as d:
        ref = mc.mirror(mc.load(model)).forward(
            d["betas"], mc.mirror_pose(d["hand_pose"]), mc.mirror_pose(d["global_orient"]),
            mc.mirror_points(d["transl"])).vertices
    a = GltfAsset(out / "hand_left.glb")
    assert a.skin_influences()[0].shape[1] > 4
    err = max(np.abs(gltf_to_blender(a.evaluate(k / FPS)) - ref[k]).max()
              for k in range(len(ref)))
    print(f"make_hands dense model, left glb: max error {err:.2e} m")
    assert err <= DENSE_TOL


def _bad_poses(tmp_path, kind):
    p = tmp_path / f"{kind}.npz"
    m = make_motion(frames=3)
    arrays = dict(betas=m.betas, hand_pose=m.hand_pose, global_orient=m.global_orient,
                  transl=m.transl)
    if kind == "missing_key":
        del arrays["transl"]
    elif kind == "bad_shape":
        arrays["hand_pose"] = arrays["hand_pose"][:, :44]
    elif kind == "frames_mismatch":
        arrays["transl"] = arrays["transl"][:2]
    elif kind == "nan":
        arrays["global_orient"] = arrays["global_orient"].copy()
        arrays["global_orient"][1, 2] = np.nan
    elif kind == "pickled":
        arrays["hand_pose"] = np.array([object()] * 3, dtype=object)
    elif kind == "too_many_frames":  # one more than the default --max-frames
        frames = MAX_FRAMES + 1
        arrays.update(hand_pose=np.zeros((frames, 45)), global_orient=np.zeros((frames, 3)),
                      transl=np.zeros((frames, 3)))
    if kind == "garbage":
        p.write_bytes(b"not an npz file")
    elif kind in ("truncated", "npy", "no_suffix"):
        np.savez_compressed(p, **arrays)
        data = p.read_bytes()
        if kind == "truncated":
            p.write_bytes(data[: len(data) // 2])
        elif kind == "npy":
            np.save(tmp_path / "a.npy", arrays["hand_pose"])
            (tmp_path / "a.npy").replace(p)
        else:  # a member named 'betas' instead of 'betas.npy'
            members = dict(zip(*_zip_members(data)))
            members["betas"] = members.pop("betas.npy")
            with zipfile.ZipFile(p, "w") as z:
                for name, member in members.items():
                    z.writestr(name, member)
    else:
        np.savez(p, **arrays)
    return p


def _zip_members(data: bytes):
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        names = z.namelist()
        return names, [z.read(n) for n in names]


BAD_INPUTS = {
    "missing model": (lambda t: ["--model", t / "nope.pkl"], r"--model: no such file"),
    "corrupt model": (lambda t: ["--model", _write(t / "bad.npz", b"junk")], r"--model: .*bad"),
    "nine betas": (lambda t: ["--betas", *["0.1"] * 9], r"expected 10 numbers, got 9"),
    "text beta": (lambda t: ["--betas", *["0.1"] * 9, "x"], r"--betas"),
    "nan beta": (lambda t: ["--betas", *["0"] * 9, "nan"], r"NaN"),
    "huge beta": (lambda t: ["--betas", *["0"] * 9, "50"], r"\[-10, 10\]"),
    "missing poses": (lambda t: ["--poses", t / "none.npz"], r"--poses: no such file"),
    "poses missing key": (lambda t: ["--poses", _bad_poses(t, "missing_key")], r"missing.*transl"),
    "poses bad shape": (lambda t: ["--poses", _bad_poses(t, "bad_shape")], r"\(T, 45\)"),
    "poses frames": (lambda t: ["--poses", _bad_poses(t, "frames_mismatch")], r"transl.*\(3, 3\)"),
    "poses nan": (lambda t: ["--poses", _bad_poses(t, "nan")], r"NaN"),
    "poses pickle": (lambda t: ["--poses", _bad_poses(t, "pickled")], r"--poses"),
    "poses garbage": (lambda t: ["--poses", _bad_poses(t, "garbage")], r"not a readable"),
    "poses truncated": (lambda t: ["--poses", _bad_poses(t, "truncated")],
                        r"--poses: .*not a readable \.npz file"),
    "poses npy": (lambda t: ["--poses", _bad_poses(t, "npy")], r"--poses: .*not a readable"),
    "poses member without .npy": (lambda t: ["--poses", _bad_poses(t, "no_suffix")],
                                  r"member 'betas' is not a \.npy array"),
    "poses over the frame limit": (lambda t: ["--poses", _bad_poses(t, "too_many_frames")],
                                   rf"{MAX_FRAMES + 1} frames, more than the limit of "
                                   rf"{MAX_FRAMES} \(raise it with --max-frames\)"),
    "poses over --max-frames": (lambda t: ["--poses", _bad_poses(t, "ok"), "--max-frames", "2"],
                                r"3 frames, more than the limit of 2"),
    "max-frames zero": (lambda t: ["--max-frames", "0"], r"--max-frames: must be at least 1"),
    "hostile model": (lambda t: ["--model", _write(t / "deep.pkl", b"\x80\x02}N"
                                                   + b"\x85" * 100_000 + b"Ns.")],
                      r"--model: .*nested more than"),
    "out inside a file": (lambda t: ["--out", _write(t / "afile", b"x") / "sub"],
                          r"--out: .*is a file, not a folder"),
    "bad fps": (lambda t: ["--fps", "0"], r"--fps: expected a frame rate"),
    "bad format": (lambda t: ["--formats", "glb,obj"], r"--formats"),
    "bad hands": (lambda t: ["--hands", "three"], r"--hands"),
    "out is a file": (lambda t: ["--out", _write(t / "afile", b"x")], r"not a folder"),
}


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_exits_2_and_writes_nothing(tmp_path, case):
    make_args, pattern = BAD_INPUTS[case]
    out = tmp_path / "out"
    out.mkdir()
    old = out / "hand_right.glb"
    old.write_bytes(b"previous export")
    args = make_args(tmp_path)
    if "--out" not in args:
        args += ["--out", out]
    r, _ = run_script(args, tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "error" in r.stderr and re.search(pattern, r.stderr), r.stderr
    assert "Traceback" not in r.stderr
    assert [p.name for p in out.iterdir()] == ["hand_right.glb"]
    assert old.read_bytes() == b"previous export"


def test_each_hand_gets_its_own_motion_or_the_mirror_image(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("make_hands_script", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, script)  # dataclasses look their module up
    spec.loader.exec_module(script)
    assert script.MAX_FRAMES == MAX_FRAMES
    m = make_motion(frames=4, seed=3)
    left = mc.HandParams(m.betas, m.hand_pose, m.global_orient, m.transl, "left")
    hands = script.load_poses(mc.write_params_file(tmp_path / "left.npz", left))
    assert list(hands) == ["left"]
    plan = script.plan_motions(hands, ("right", "left"))
    np.testing.assert_array_equal(plan["left"].hand_pose, m.hand_pose)  # as in the file
    np.testing.assert_array_equal(plan["right"].hand_pose, mc.mirror_pose(m.hand_pose))
    np.testing.assert_array_equal(plan["right"].transl, mc.mirror_points(m.transl))
    right = mc.HandParams(m.betas + 1, m.hand_pose[::-1], m.global_orient, m.transl)
    two = script.load_poses(mc.write_params_file(tmp_path / "two.npz",
                                                 {"right": right, "left": left}))
    plan = script.plan_motions(two, ("right", "left"), betas=np.full(10, 0.5))
    np.testing.assert_array_equal(plan["right"].hand_pose, m.hand_pose[::-1])
    np.testing.assert_array_equal(plan["left"].hand_pose, m.hand_pose)
    assert np.all(plan["right"].betas == 0.5) and np.all(plan["left"].betas == 0.5)


@pytest.mark.blender
def test_two_hand_poses_file(blender, tmp_path):
    """A two-hand parameter file: each hand's files reproduce that hand's own parameters."""
    rng = np.random.default_rng(17)
    t = 3
    hands = {side: mc.HandParams(rng.normal(size=10), rng.normal(scale=0.4, size=(t, 45)),
                                 rng.normal(scale=0.5, size=(t, 3)),
                                 rng.normal(scale=0.05, size=(t, 3)), side)
             for side in SIDES}
    path = mc.write_params_file(tmp_path / "two.npz", hands)
    out = tmp_path / "out"
    r, _ = run_script(["--poses", path, "--formats", "glb", "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    for side, p in hands.items():
        ref = mc.default_model(side).forward(p.betas, p.hand_pose, p.global_orient,
                                             p.transl).vertices
        a = GltfAsset(out / f"hand_{side}.glb")
        err = max(np.abs(gltf_to_blender(a.evaluate(k / FPS)) - ref[k]).max() for k in range(t))
        print(f"two-hand poses file, {side} glb: {err:.2e} m")
        assert err <= TOL


def test_help_lists_the_public_arguments(tmp_path):
    r, _ = run_script(["--help"], tmp_path)
    assert r.returncode == 0
    for opt in ("--model", "--hands", "--betas", "--poses", "--fps", "--bake-shape",
                "--formats", "--out", "--max-frames"):
        assert opt in r.stdout


@pytest.mark.skipif(shutil.which("blender") is None,
                    reason="no blender binary on PATH (Debian: apt-get install blender)")
def test_real_blender_binary(tmp_path):
    """``blender -b --python scripts/make_hands.py -- ...``: Blender 4.2+ builds the files;
    older Blender (Debian's 3.4) refuses with a clear message and writes nothing."""
    blender = shutil.which("blender")
    # a user's environment, not this process's: the bpy wheel sets OCIO (its own colour
    # config), which an older Blender binary cannot load
    env = {k: os.environ[k] for k in ("PATH", "HOME", "LANG", "TMPDIR") if k in os.environ}
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender_user")
    v = subprocess.run([blender, "-b", "--version"], capture_output=True, text=True, env=env,
                       timeout=120)
    version = tuple(int(x) for x in re.search(r"Blender (\d+)\.(\d+)", v.stdout).groups())
    out = tmp_path / "out"
    r = subprocess.run([blender, "-b", "--factory-startup", "--python", str(SCRIPT), "--",
                        "--hands", "right", "--formats", "glb", "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=300)
    if version >= (4, 2):
        assert r.returncode == 0, r.stderr
        assert (out / "hand_right.glb").is_file()
    else:
        assert r.returncode == 2
        assert "too old" in r.stderr and "4.2" in r.stderr
        assert not out.exists()


@pytest.mark.blender
def test_blender_form_through_the_wheel(tmp_path):
    """The ``blender -b --python make_hands.py -- ARGS`` code path (bpy preloaded, arguments
    after ``--``), run by the bpy wheel as Blender would run it."""
    out = tmp_path / "out"
    code = ("import sys, runpy, bpy; "
            f"sys.argv = ['blender', '-b', '--python', {str(SCRIPT)!r}, '--', '--hands', "
            f"'right', '--formats', 'glb,blend', '--out', {str(out)!r}]; "
            f"runpy.run_path({str(SCRIPT)!r}, run_name='__main__')")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender_user"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["hand_right.glb", "hands.blend"]
    report = run_validator(out / "hand_right.glb")
    assert report["issues"]["numErrors"] == 0, issues_text(report)
