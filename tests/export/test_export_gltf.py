"""glTF export of both hands, read back without Blender: Khronos validator, structure, and
skin + morph evaluation in numpy (gltf_eval) against mano_core forward, frame by frame."""

from __future__ import annotations

import numpy as np
import pytest

import mano_core as mc
from export_support import (DENSE_TOL, SIDES, TOL, build_hand, canonical_triangles, issues_text,
                            run_validator)
from gltf_eval import GltfAsset, gltf_to_blender
from mano_core import naming
from synth_hand import synthetic_hand

pytestmark = pytest.mark.blender


def _asset(exported, side) -> GltfAsset:
    return GltfAsset(exported.paths[(side, "GLTF_WEB")])


@pytest.mark.parametrize("side", SIDES)
def test_validator_reports_no_errors_and_no_warnings(exported, side):
    report = run_validator(exported.paths[(side, "GLTF_WEB")])
    issues = report["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues_text(report)
    assert report["info"]["hasSkins"] and report["info"]["hasMorphTargets"]
    assert report["info"]["animationCount"] == 1


@pytest.mark.parametrize("side", SIDES)
def test_one_skin_of_the_16_mano_joints_with_mano_parents(exported, side):
    a = _asset(exported, side)
    g = a.gltf
    assert len(g.skins) == 1
    joints = [g.nodes[j].name for j in g.skins[0].joints]
    names = [naming.bone_name(k, side) for k in range(16)]
    assert sorted(joints) == sorted(names)
    by_name = {n.name: i for i, n in enumerate(g.nodes)}
    for k, name in enumerate(names):
        parent = a.parent[by_name[name]]
        want = -1 if naming.PARENTS[k] < 0 else by_name[names[naming.PARENTS[k]]]
        assert parent == want, name
    # no leaf bones and no armature node: 16 joints + the mesh node
    assert len(g.nodes) == 17
    assert g.nodes[by_name[names[0]]].name in {g.nodes[i].name for i in g.scenes[g.scene].nodes}


@pytest.mark.parametrize("side", SIDES)
def test_morph_targets_are_the_betas_then_the_135_correctives(exported, side):
    a = _asset(exported, side)
    want = [naming.beta_key(n) for n in range(10)] + list(naming.corrective_keys())
    assert a.target_names() == want
    assert a.morph_positions().shape[0] == 145


@pytest.mark.parametrize("side", SIDES)
def test_vertex_count_and_order_are_the_models(exported, side):
    model = mc.default_model(side)
    a = _asset(exported, side)
    base = gltf_to_blender(a.positions())
    assert base.shape == model.v_template.shape
    np.testing.assert_allclose(base, model.v_template, atol=1e-6, rtol=0)
    # the same triangles with the same winding (the left hand's are re-wound by mirroring)
    assert canonical_triangles(a.triangles()) == canonical_triangles(model.faces)
    # beta morph targets are the shape blend shapes, vertex for vertex
    d = gltf_to_blender(a.morph_positions()[:10])
    np.testing.assert_allclose(d, model.shapedirs.transpose(2, 0, 1), atol=1e-6, rtol=0)


@pytest.mark.parametrize("side", SIDES)
def test_animation_keys_bones_and_weights_at_every_frame(exported, side):
    a = _asset(exported, side)
    m = exported.motion
    times = np.arange(m.frames) / exported.fps  # frame k at k / fps, the first at 0
    chans = a.channels()
    names = {a.gltf.nodes[c.node].name for c in chans if c.path == "rotation"}
    assert names == {naming.bone_name(k, side) for k in range(16)}
    for c in chans:
        np.testing.assert_allclose(c.times, times, rtol=0, atol=1e-6)
    (w,) = [c for c in chans if c.path == "weights"]
    per_frame = w.values.reshape(m.frames, 145)
    np.testing.assert_allclose(per_frame[:, :10], np.broadcast_to(m.betas, (m.frames, 10)),
                               atol=1e-6)
    # the correctives move with the pose (baked from the drivers), |Q - I| entries <= 2
    assert np.all(np.abs(per_frame[:, 10:]) <= 2.0 + 1e-6)
    assert np.ptp(per_frame[:, 10:], axis=0).max() > 0.1


@pytest.mark.parametrize("side", SIDES)
def test_file_alone_reproduces_forward_at_every_frame(exported, side):
    a = _asset(exported, side)
    m = exported.motion
    ref = m.reference(mc.default_model(side))
    errs = [np.abs(gltf_to_blender(a.evaluate(k / exported.fps)) - ref[k]).max()
            for k in range(m.frames)]
    print(f"glTF {side}: max error {max(errs):.2e} m over {m.frames} frames")
    assert max(errs) <= TOL


def test_static_pose_export_without_action(clean_scene, addon, tmp_path, motion):
    """A posed hand without an action: node TRS and morph weights hold the current pose."""
    bpy = clean_scene
    arm = build_hand(bpy, addon, "left", betas=motion.betas)
    hp, go, tr = motion.for_side("left")
    addon.hand.set_pose(arm, hp[3], go[3], tr[3])
    bpy.context.view_layer.update()
    path = addon.export.export_hand(arm, tmp_path / "posed.glb", "GLTF_WEB")
    a = GltfAsset(path)
    assert not a.gltf.animations
    ref = mc.default_model("left").forward(motion.betas, hp[3], go[3], tr[3]).vertices
    err = np.abs(gltf_to_blender(a.evaluate()) - ref).max()
    print(f"glTF static pose: max error {err:.2e} m")
    assert err <= TOL
    report = run_validator(path)
    assert (report["issues"]["numErrors"], report["issues"]["numWarnings"]) == (0, 0), \
        issues_text(report)


def test_dense_weights_need_all_influences(clean_scene, addon, tmp_path, motion):
    """Official MANO weights are dense (16 per vertex, many tiny). Four influences deviate;
    all influences lose only those <= 1e-4 (the exporter's floor) and stay within the bound."""
    bpy = clean_scene
    model = synthetic_hand(dense=True)
    path = mc.save(model, tmp_path / "dense.npz")
    arm = build_hand(bpy, addon, "right", model_path=str(path), betas=motion.betas,
                     motion=motion)
    ref = motion.reference(mc.load(path))
    fps = bpy.context.scene.render.fps
    errs = {}
    for all_inf in (False, True):
        out = addon.export.export_hand(arm, tmp_path / f"dense_{all_inf}.glb", "GLTF_WEB",
                                       all_influences=all_inf)
        a = GltfAsset(out)
        idx, _ = a.skin_influences()
        assert (idx.shape[1] == 4) == (not all_inf)
        errs[all_inf] = max(np.abs(gltf_to_blender(a.evaluate(k / fps)) - ref[k]).max()
                            for k in range(motion.frames))
        report = run_validator(out)
        assert (report["issues"]["numErrors"], report["issues"]["numWarnings"]) == (0, 0), \
            issues_text(report)
    # FBX keeps every influence
    from fbx_readback import import_fbx

    fbx = addon.export.export_hand(arm, tmp_path / "dense.fbx", "FBX_UNITY")
    err_fbx = np.abs(import_fbx(fbx, anim_offset=0.0).play(range(motion.frames))
                     - ref).max()
    print(f"dense weights: glTF 4 influences {errs[False]:.2e} m, all influences "
          f"{errs[True]:.2e} m; FBX {err_fbx:.2e} m")
    assert errs[True] <= DENSE_TOL < errs[False]
    assert err_fbx <= 1e-6
