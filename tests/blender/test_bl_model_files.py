"""add_hand with model files: .pkl written by mano_core.save, mirroring, left files, bad input."""

import pickle

import numpy as np
import pytest

import mano_core as mc
from blender_synth import make_model
from bl_helpers import datablock_counts, evaluated_vertices, hand_objects, random_params

TOL = 1e-6  # metres: measured ~1e-7 m


def _check_exact(bpy, side, model, seed):
    _, mesh_obj = hand_objects(bpy, side)
    betas, hp, go, tr = random_params(np.random.default_rng(seed))
    bpy.ops.mano.set_pose(target=mesh_obj.parent.name, hand_pose=hp.reshape(15, 3),
                          global_orient=go, transl=tr)
    arm = mesh_obj.parent
    arm.mano.betas = betas
    b32 = np.array(arm.mano.betas)
    ref = model.forward(b32, hp, go, tr).vertices
    err = np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max()
    assert err <= TOL, err
    return err


@pytest.fixture(scope="module")
def right_pkl(tmp_path_factory):
    model = make_model(5)
    path = tmp_path_factory.mktemp("models") / "hand_r.pkl"
    mc.save(model, path)
    return path, mc.load(path)


def test_pkl_right_file_and_its_mirror(clean_scene, right_pkl):
    bpy = clean_scene
    path, model = right_pkl
    assert bpy.ops.mano.add_hand(side="BOTH", model_path=str(path)) == {"FINISHED"}
    assert _check_exact(bpy, "right", model, 1) <= TOL
    assert _check_exact(bpy, "left", mc.mirror(model), 2) <= TOL
    assert len(hand_objects(bpy, "right")[1].data.vertices) == model.num_verts


def test_left_file_is_used_as_is(clean_scene, addon, tmp_path, right_pkl):
    bpy = clean_scene
    rpath, right = right_pkl
    good_left = mc.mirror(right)
    # a left file with the known defect of MANO_LEFT.pkl: x of shapedirs not mirrored
    sd = np.array(good_left.shapedirs)
    sd[:, 0, :] *= -1
    bad_left = good_left.replace(shapedirs=sd)
    lpath = tmp_path / "hand_l.npz"
    mc.save(bad_left, lpath)
    assert bpy.ops.mano.add_hand(side="LEFT", model_path=str(lpath)) == {"FINISHED"}
    assert _check_exact(bpy, "left", mc.load(lpath), 3) <= TOL  # as is, not "fixed"
    model, notes = addon.models.hand_model("left", str(lpath), str(rpath))
    assert model.side == "left" and any("shapedirs" in n for n in notes)
    gpath = tmp_path / "good_l.npz"
    mc.save(good_left, gpath)
    _, notes = addon.models.hand_model("left", str(gpath), str(rpath))
    assert not any("differs" in n for n in notes)
    _, notes = addon.models.hand_model("left", str(lpath), "")  # no right file: no audit
    assert not any("differs" in n for n in notes)


class _Hostile:
    def __reduce__(self):
        import os
        return (os.system, ("touch HOSTILE_MARKER",))


def _bad_files(tmp_path):
    files = {}
    files["missing"] = tmp_path / "nope.pkl"
    (tmp_path / "corrupt.pkl").write_bytes(b"\x80\x02garbage" * 10)
    files["corrupt"] = tmp_path / "corrupt.pkl"
    marker = tmp_path / "HOSTILE_MARKER"
    (tmp_path / "hostile.pkl").write_bytes(pickle.dumps(_Hostile(), protocol=2))
    files["hostile"] = tmp_path / "hostile.pkl"
    m = make_model(1)
    arrays = {f: np.asarray(getattr(m, f)) for f in
              ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "parents",
               "faces", "hands_components", "hands_mean")}
    arrays["posedirs"] = arrays["posedirs"][:, :, :100]
    np.savez(tmp_path / "shapes.npz", **arrays)
    files["wrong shapes"] = tmp_path / "shapes.npz"
    (tmp_path / "text.npz").write_text("not a zip")
    files["not npz"] = tmp_path / "text.npz"
    files["directory"] = tmp_path
    return files, marker


@pytest.mark.parametrize("kind", ["missing", "corrupt", "hostile", "wrong shapes", "not npz",
                                  "directory"])
@pytest.mark.parametrize("side", ["RIGHT", "BOTH"])
def test_bad_model_file_leaves_scene_unchanged(clean_scene, tmp_path, monkeypatch, kind, side):
    bpy = clean_scene
    monkeypatch.chdir(tmp_path)
    bpy.ops.mano.add_hand(side="LEFT")  # something already in the scene
    files, marker = _bad_files(tmp_path)
    before = datablock_counts(bpy)
    names = sorted(o.name for o in bpy.data.objects)
    with pytest.raises(RuntimeError, match="MANO"):
        bpy.ops.mano.add_hand(side=side, model_path=str(files[kind]))
    assert datablock_counts(bpy) == before
    assert sorted(o.name for o in bpy.data.objects) == names
    assert not marker.exists()


def test_failure_during_build_removes_everything(clean_scene, addon, monkeypatch):
    bpy = clean_scene

    def broken(*args, **kwargs):
        raise ValueError("simulated failure in the drivers stage")

    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    before = datablock_counts(bpy)
    real = addon.builder._make_drivers
    calls = []

    def second_fails(mesh_obj, arm, names):  # the right hand builds, the left one fails
        calls.append(arm.name)
        if len(calls) == 2:
            broken()
        real(mesh_obj, arm, names)

    for patch in (broken, second_fails):
        monkeypatch.setattr(addon.builder, "_make_drivers", patch)
        with pytest.raises(RuntimeError, match="simulated"):
            bpy.ops.mano.add_hand(side="BOTH")
        assert datablock_counts(bpy) == before
        assert bpy.context.mode == "OBJECT"
        assert bpy.context.active_object == cube and cube.select_get()
    assert calls == ["MANO.R", "MANO.L"]


def test_wrong_parameter_sizes_are_clear_errors(clean_scene, addon):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    arm, _ = hand_objects(bpy, "right")
    with pytest.raises(RuntimeError, match="45 or 48 numbers"):
        bpy.ops.mano.set_pose(values="0.1 0.2 0.3")
    with pytest.raises(RuntimeError, match="1 to 45"):
        bpy.ops.mano.set_pose(pca=" ".join(["0.1"] * 46))
    with pytest.raises(RuntimeError, match="numbers"):
        bpy.ops.mano.set_pose(values="0.1 abc")
    with pytest.raises((ValueError, TypeError), match="45"):
        bpy.ops.mano.set_pose(hand_pose=[[0.0] * 3] * 14)
    with pytest.raises(ValueError, match="hand_pose: expected 45 or 48"):
        addon.hand.set_pose(arm, np.zeros(44))
    with pytest.raises(ValueError, match="transl"):
        addon.hand.set_pose(arm, np.zeros(45), transl=np.zeros(2))
    with pytest.raises(ValueError, match="betas: expected 10"):
        addon.hand.set_betas(arm, np.zeros(9))
    with pytest.raises(RuntimeError, match="no object named"):
        bpy.ops.mano.set_pose(target=arm.children[0].name + "_nope")
    # the mesh names its hand too
    assert bpy.ops.mano.reset_pose(target=arm.children[0].name) == {"FINISHED"}


def test_operators_need_a_hand(clean_scene):
    bpy = clean_scene
    bpy.ops.mesh.primitive_cube_add()
    with pytest.raises(RuntimeError, match="not a MANO hand"):
        bpy.ops.mano.update_joints()
    bpy.ops.mano.add_hand(side="RIGHT")
    with pytest.raises(RuntimeError, match="no left hand"):
        bpy.ops.mano.mirror_pose()


def test_model_with_fewer_betas(clean_scene, tmp_path):
    bpy = clean_scene
    m = make_model(3)
    m4 = m.replace(shapedirs=np.array(m.shapedirs)[:, :, :4])
    path = tmp_path / "four_betas.npz"
    mc.save(m4, path)
    assert bpy.ops.mano.add_hand(side="RIGHT", model_path=str(path)) == {"FINISHED"}
    arm, mesh_obj = hand_objects(bpy, "right")
    keys = [k.name for k in mesh_obj.data.shape_keys.key_blocks]
    assert keys[:6] == ["Basis", "beta_00", "beta_01", "beta_02", "beta_03", "pc_index1_00"]
    betas = np.array([1.5, -2.0, 0.5, 3.0])
    for n, b in enumerate(betas):
        mesh_obj.data.shape_keys.key_blocks[f"beta_{n:02d}"].value = b
    assert bpy.ops.mano.update_joints() == {"FINISHED"}
    hp = np.random.default_rng(1).normal(size=45) * 0.5
    bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3))
    ref = mc.load(path).forward(betas, hp).vertices
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= TOL
