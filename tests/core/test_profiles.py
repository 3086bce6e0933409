"""Dataset and library profiles: each test writes a small file in the source's exact layout from
known parameters, computes the expected vertices as the source's own loader does (independent
code in ``loaders.py``, following its published flags), and checks that ``forward`` of the
imported canonical parameters reproduces them, for both hands where the source has both."""

import json
import pickle
import warnings

import numpy as np
import pytest

import loaders
import mano_core as mc
import torchpickle
from synth import make_model

TOL = 1e-10  # metres; float64 throughout, measured about 1e-15 (1e-13 through millimetres)
T = 3


@pytest.fixture(scope="module")
def right():
    return make_model(3, verts_per_joint=5)


@pytest.fixture(scope="module")
def left_fixed(right):
    return mc.mirror(right)


@pytest.fixture(scope="module")
def left_official(left_fixed):
    """A left model with the official MANO_LEFT.pkl's defect: shapedirs not mirrored in x."""
    sd = np.array(left_fixed.shapedirs)
    sd[:, 0, :] *= -1
    return left_fixed.replace(shapedirs=sd)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def tips(model):
    return list(model.tip_vertex_ids)


def pca_coeffs(rng, t, n):
    """Coefficients of natural poses: variance decaying with the component index."""
    return rng.normal(size=(t, n)) * (0.9 * 0.85 ** np.arange(n))


def mesh(hands, side, model):
    p = hands[side]
    return p.model_for(model).forward(p.betas, p.hand_pose, p.global_orient, p.transl).vertices


def err(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max())


# ---------------------------------------------------------------------- FreiHAND
def test_freihand(tmp_path, rng, right):
    theta = np.concatenate([rng.normal(scale=0.3, size=(T, 48)), rng.normal(size=(T, 10)),
                            rng.uniform(100, 200, size=(T, 2)), rng.uniform(400, 800, (T, 1))], 1)
    k = np.stack([[[600 + 10 * i, 0, 112], [0, 590, 110], [0, 0, 1]] for i in range(T)]).astype(float)
    (tmp_path / "training_mano.json").write_text(json.dumps([[list(t)] for t in theta]))
    (tmp_path / "training_K.json").write_text(json.dumps(k.tolist()))
    hands = mc.read_params(tmp_path / "training_mano.json", "freihand", model=right)
    # utils/model.py: load_model(ncomps=45, flat_hand_mean=False, use_pca=False), root keypoint 9
    # (MANO joint 4 regressed from the posed mesh) placed at [(uv - pp), f] / scale
    hand = theta[:, 3:48] + right.hands_mean
    verts, _ = loaders.lbs(right, theta[:, 48:58], np.concatenate([theta[:, :3], hand], 1))
    focal = 0.5 * (k[:, 0, 0] + k[:, 1, 1])
    root = np.concatenate([theta[:, 58:60] - k[:, :2, 2], focal[:, None]], 1) / theta[:, 60:]
    expected = verts + (root - np.einsum("v,tvc->tc", right.J_regressor[4], verts))[:, None]
    assert set(hands) == {"right"}
    assert err(mesh(hands, "right", right), expected) < TOL


# ---------------------------------------------------------------------- HO-3D / H2O-3D
def ho3d_frames(tmp_path, rng, two_hands, protocol):
    meta = tmp_path / "meta"
    meta.mkdir()
    truth = []
    for i in range(T):
        beta = rng.normal(size=10).astype(np.float32)
        d = {"camMat": np.eye(3), "objRot": rng.normal(size=(3, 1)), "objName": "003_cracker_box",
             "handBeta": beta}
        hands = {}
        for side in (("right", "left") if two_hands else ("right",)):
            pose, trans = rng.normal(scale=0.3, size=48), rng.normal(scale=0.1, size=3) - [0, 0, .5]
            key = {"right": "rightHand", "left": "leftHand"}[side] if two_hands else "hand"
            d[key + "Pose"], d[key + "Trans"] = pose, trans
            hands[side] = (pose, trans)
        truth.append((beta, hands))
        (meta / f"{i:04d}.pkl").write_bytes(pickle.dumps(d, protocol=protocol))
    (meta / "0099.pkl").write_bytes(pickle.dumps({"handJoints3D": np.zeros(3), "handPose": None,
                                                  "objRot": None}, protocol=protocol))
    return meta, truth


@pytest.mark.parametrize("two_hands, protocol", [(False, 2), (True, 4)])
def test_ho3d(tmp_path, rng, right, left_official, two_hands, protocol):
    meta, truth = ho3d_frames(tmp_path, rng, two_hands, protocol)
    models = {"right": right, "left": left_official}
    gl = mc.read_params(meta, "ho3d", model=right, left_model=left_official)
    cv = mc.read_params(meta, "ho3d", model=right, left_model=left_official, camera="opencv")
    assert set(gl) == ({"right", "left"} if two_hands else {"right"})
    for side in gl:
        # vis_HO3D.py: load_model(ncomps=6, flat_hand_mean=True); fullpose[:] = handPose
        expected = np.concatenate([
            loaders.lbs(models[side], b, h[side][0][None], h[side][1])[0] for b, h in truth])
        assert err(mesh(gl, side, models[side]), expected) < TOL
        # the OpenGL -> OpenCV flip the dataset's projection applies (coord_change_mat)
        assert err(mesh(cv, side, models[side]), expected * [1, -1, -1]) < TOL
        assert list(gl[side].frames) == [0, 1, 2]  # the evaluation-style file is left out


# ---------------------------------------------------------------------- DexYCB
def write_dexycb(root, rng, side, n_frames=4):
    seq = root / "20200709-subject-01" / "20200709_141754"
    cam = seq / "836212060125"
    cam.mkdir(parents=True)
    (seq / "meta.yml").write_text(f"num_frames: {n_frames}\nmano_sides:\n- {side}\n"
                                  "mano_calib:\n- 20200709-subject-01\nycb_ids: [1, 11]\n")
    betas = rng.normal(size=10)
    calib = root / "calibration" / "mano_20200709-subject-01"
    calib.mkdir(parents=True)
    (calib / "mano.yml").write_text("betas:\n" + "".join(f"- {float(b)!r}\n" for b in betas))
    poses = []
    for i in range(n_frames):
        pm = np.concatenate([rng.normal(scale=0.5, size=3), pca_coeffs(rng, 1, 45)[0],
                             rng.normal(scale=0.1, size=3) + [0, 0, 0.6]]).astype(np.float32)
        if i == 1:
            pm[:] = 0  # no hand in this frame
        poses.append(pm)
        np.savez_compressed(cam / f"labels_{i:06d}.npz", seg=np.zeros((4, 4), np.uint8),
                            pose_y=np.zeros((2, 3, 4), np.float32), pose_m=pm[None],
                            joint_3d=-np.ones((1, 21, 3), np.float32))
    return cam, betas, np.stack(poses)


@pytest.mark.parametrize("side", ["right", "left"])
def test_dexycb(tmp_path, rng, right, left_official, side):
    pytest.importorskip("yaml", reason="DexYCB's .yml files need the 'profiles' extra")
    cam, betas, pm = write_dexycb(tmp_path, rng, side)
    model = {"right": right, "left": left_official}[side]
    hands = mc.read_params(cam, "dexycb", model=right, left_model=left_official)
    # manopth ManoLayer(flat_hand_mean=False, ncomps=45, use_pca=True)(pose_m[:, :48], betas,
    # pose_m[:, 48:51]) / 1000
    keep = [0, 2, 3]
    mm, _ = loaders.manopth_layer(model, pm[keep, :48].astype(float), betas,
                                  pm[keep, 48:51].astype(float), use_pca=True, ncomps=45,
                                  flat_hand_mean=False, side=side, tips=tips(model))
    assert set(hands) == {side} and list(hands[side].frames) == keep
    assert err(mesh(hands, side, model), mm / 1000) < TOL


def test_dexycb_without_meta_needs_side_and_betas(tmp_path, rng, right):
    pm = np.concatenate([np.zeros(3), pca_coeffs(rng, 1, 45)[0], [0, 0, .5]]).astype(np.float32)
    np.savez(tmp_path / "labels_000000.npz", pose_m=pm[None])
    with pytest.raises(mc.ModelFormatError, match="give side= and betas="):
        mc.read_params(tmp_path, "dexycb", model=right)
    (tmp_path / "betas.txt").write_text(" ".join(map(str, rng.normal(size=10))))
    hands = mc.read_params(tmp_path, "dexycb", model=right, side="left",
                           betas=tmp_path / "betas.txt")
    assert set(hands) == {"left"}


# ---------------------------------------------------------------------- InterHand2.6M
def test_interhand(tmp_path, rng, right, left_fixed):
    ids = ["1290", "1284", "1296"]  # sorted by number: 1284, 1290, 1296
    params = {}
    for f in ids:
        params[f] = {s: {"pose": list(rng.normal(scale=0.3, size=48)),
                         "shape": list(rng.normal(size=10)),
                         "trans": list(rng.normal(scale=0.2, size=3))} for s in ("right", "left")}
    params["1290"]["left"] = None
    (tmp_path / "mano.json").write_text(json.dumps({"13": params}))
    r = mc.lbs.rodrigues(np.array([0.3, -1.2, 0.4]))
    campos = [300.0, -120.0, 950.0]
    (tmp_path / "cam.json").write_text(json.dumps({"13": {
        "campos": {"400262": campos}, "camrot": {"400262": r.tolist()},
        "focal": {"400262": [1200, 1200]}, "princpt": {"400262": [160, 240]}}}))
    world = mc.read_params(tmp_path / "mano.json", "interhand", model=right)
    cam = mc.read_params(tmp_path / "mano.json", "interhand", model=right,
                         camera=tmp_path / "cam.json", camera_id=400262)
    models = {"right": right, "left": left_fixed}  # the left hand with the shapedirs fix
    for side in ("right", "left"):
        order = [f for f in ("1284", "1290", "1296") if params[f][side] is not None]
        pose = np.array([params[f][side]["pose"] for f in order])
        # smplx.create('mano', use_pca=False): flat_hand_mean=False (the default)
        verts = np.concatenate([loaders.smplx_mano(
            models[side], pose[i:i + 1, :3], pose[i:i + 1, 3:], params[f][side]["shape"],
            np.array(params[f][side]["trans"]), use_pca=False) for i, f in enumerate(order)])
        assert err(mesh(world, side, models[side]), verts) < TOL
        # MANO_render/render.py: mesh (mm) -> R mesh + t with t = -R campos
        in_cam = loaders.transform(verts * 1000, r, -r @ campos) / 1000
        assert err(mesh(cam, side, models[side]), in_cam) < TOL
    assert list(world["left"].frames) == [0, 2]


# ---------------------------------------------------------------------- ARCTIC
def test_arctic(tmp_path, rng, right, left_official):
    data = {s: {"rot": rng.normal(size=(T, 3)), "pose": rng.normal(scale=0.3, size=(T, 45)),
                "trans": rng.normal(scale=0.2, size=(T, 3)), "shape": rng.normal(size=10),
                "fitting_err": rng.uniform(size=T)} for s in ("right", "left")}
    np.save(tmp_path / "box_grab_01.mano.npy", data)  # a pickled dict, as ARCTIC ships it
    hands = mc.read_params(tmp_path / "box_grab_01.mano.npy", "arctic", model=right,
                           left_model=left_official)
    for side, model in (("right", right), ("left", left_official)):
        d = data[side]
        # smplx.MANO(use_pca=False, flat_hand_mean=False)
        expected = loaders.smplx_mano(model, d["rot"], d["pose"], d["shape"], d["trans"],
                                      use_pca=False)
        assert err(mesh(hands, side, model), expected) < TOL


# ---------------------------------------------------------------------- GRAB
def write_ply(path, verts):
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(verts)}\nproperty float x\nproperty float y\n"
              "property float z\nelement face 0\nproperty list uchar int vertex_indices\n"
              "end_header\n")
    path.write_bytes(header.encode() + np.asarray(verts, "<f4").tobytes())


def test_grab(tmp_path, rng, right, left_official):
    pytest.importorskip("plyfile", reason="GRAB's .ply templates need the 'profiles' extra")
    seq = tmp_path / "grab" / "s1"
    seq.mkdir(parents=True)
    meshes = tmp_path / "tools" / "subject_meshes" / "male"
    meshes.mkdir(parents=True)
    members = {"n_comps": 24, "gender": "male", "framerate": 120.0, "n_frames": T}
    templates = {}
    for side, key, model in (("right", "rhand", right), ("left", "lhand", left_official)):
        vt = (model.v_template + rng.normal(scale=0.003, size=model.v_template.shape))
        vt = vt.astype(np.float32).astype(float)  # the .ply stores float32
        write_ply(meshes / f"s1_{key}.ply", vt)
        templates[side] = vt
        members[key] = {"params": {"global_orient": rng.normal(size=(T, 3)).astype(np.float32),
                                   "hand_pose": pca_coeffs(rng, T, 24).astype(np.float32),
                                   "transl": rng.normal(scale=0.2, size=(T, 3)).astype(np.float32),
                                   "fullpose": np.zeros((T, 45), np.float32)},
                        "vtemp": f"tools/subject_meshes/male/s1_{key}.ply"}
    np.savez(seq / "mug_pass_1.npz", **members)
    hands = mc.read_params(seq / "mug_pass_1.npz", "grab", model=right, left_model=left_official)
    for side, key, model in (("right", "rhand", right), ("left", "lhand", left_official)):
        prm = {k: v.astype(float) for k, v in members[key]["params"].items()}
        # smplx.create('mano', v_template=vtemp, num_pca_comps=24, flat_hand_mean=True)
        expected = loaders.smplx_mano(model, prm["global_orient"], prm["hand_pose"], np.zeros(10),
                                      prm["transl"], num_pca_comps=24, flat_hand_mean=True,
                                      v_template=templates[side])
        assert hands[side].v_template is not None
        assert err(mesh(hands, side, model), expected) < TOL


def test_grab_template_given_as_array(tmp_path, rng, right):
    vt = right.v_template + 0.002
    np.savez(tmp_path / "x.npz", n_comps=24, rhand={
        "params": {"global_orient": np.zeros((2, 3)), "hand_pose": np.zeros((2, 24)),
                   "transl": np.zeros((2, 3))}, "vtemp": "missing.ply"})
    with pytest.warns(mc.ConventionWarning, match="no right template"):
        plain = mc.read_params(tmp_path / "x.npz", "grab", model=right)
    assert plain["right"].v_template is None
    given = mc.read_params(tmp_path / "x.npz", "grab", model=right, templates={"right": vt})
    assert err(mesh(given, "right", right), mesh(plain, "right", right) + 0.002) < TOL


# ---------------------------------------------------------------------- H2O
def test_h2o(tmp_path, rng, right, left_official):
    hp = tmp_path / "cam4" / "hand_pose_MANO"
    cp = tmp_path / "cam4" / "cam_pose"
    hp.mkdir(parents=True)
    cp.mkdir()
    rows, cams = [], []
    for i in range(T):
        row = []
        for side in ("left", "right"):
            valid = 0.0 if (side == "left" and i == 1) else 1.0
            row += [valid, *rng.normal(scale=0.2, size=3), *rng.normal(scale=0.3, size=48),
                    *rng.normal(size=10)]
        rows.append(np.array(row))
        np.savetxt(hp / f"{i:06d}.txt", np.array(row)[None])
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = mc.lbs.rodrigues(rng.normal(size=3)), rng.normal(size=3)
        cams.append(m)
        np.savetxt(cp / f"{i:06d}.txt", m.reshape(1, 16))
    rows = np.stack(rows)
    cam = mc.read_params(hp, "h2o", model=right, left_model=left_official)
    world = mc.read_params(hp, "h2o", model=right, left_model=left_official, camera="world")
    for side, o, model in (("left", 0, left_official), ("right", 62, right)):
        keep = np.flatnonzero(rows[:, o])
        h = rows[keep, o:o + 62]
        # h2oplayer.py: ManoLayer(use_pca=False, flat_hand_mean=True)(pose, shape) / 1000 + trans
        verts = np.concatenate([loaders.manopth_layer(
            model, h[i:i + 1, 4:52], h[i, 52:62], None, use_pca=False, side=side,
            tips=tips(model))[0] / 1000 + h[i, 1:4] for i in range(len(h))])
        assert err(mesh(cam, side, model), verts) < TOL
        c = np.stack(cams)[keep]
        assert err(mesh(world, side, model), loaders.transform(verts, c[:, :3, :3], c[:, :3, 3])) < TOL
    assert list(cam["left"].frames) == [0, 2]


# ---------------------------------------------------------------------- ContactPose
@pytest.mark.parametrize("n", [10, 45])
def test_contactpose(tmp_path, rng, right, left_official, n):
    fits = []
    for side in ("left", "right"):
        q = rng.normal(size=4)
        fits.append({"pose": [*rng.normal(scale=0.5, size=3), *pca_coeffs(rng, 1, n)[0]],
                     "betas": list(rng.normal(size=10)), "valid": True,
                     "mTc": {"translation": list(rng.normal(scale=0.1, size=3)),
                             "rotation": list(q / np.linalg.norm(q))}})
    (tmp_path / f"mano_fits_{n}.json").write_text(json.dumps(fits))
    hands = mc.read_params(tmp_path / f"mano_fits_{n}.json", "contactpose", model=right,
                           left_model=left_official)
    for p, side, model in zip(fits, ("left", "right"), (left_official, right)):
        # misc.load_mano_meshes: load_model(ncomps=N, flat_hand_mean=False); verts in hTm
        verts = loaders.mano_load_model(model, np.array(p["pose"]), p["betas"], n, False)
        mtc = np.eye(4)
        mtc[:3, :3] = loaders.quat_wxyz_to_matrix(p["mTc"]["rotation"])
        mtc[:3, 3] = p["mTc"]["translation"]
        htm = np.linalg.inv(mtc)
        assert err(mesh(hands, side, model), loaders.transform(verts, htm[:3, :3], htm[:3, 3])) < TOL


# ---------------------------------------------------------------------- OakInk
def random_quats(rng, t):
    q = rng.normal(size=(t, 16, 4)) * [0, 0.3, 0.3, 0.3] + [1, 0, 0, 0]  # angles well below pi
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@pytest.mark.parametrize("torch_values", [True, False])
def test_oakink_general_info(tmp_path, rng, right, torch_values):
    wrap = torchpickle.Tensor if torch_values else np.asarray
    folder = tmp_path / "general_info"
    folder.mkdir()
    truth = []
    for i in range(T):
        q, beta, tsl = random_quats(rng, 1)[0].astype(np.float32), rng.normal(size=10), \
            rng.normal(scale=0.2, size=3)
        extr = np.eye(4)
        extr[:3, :3], extr[:3, 3] = mc.lbs.rodrigues(rng.normal(size=3)), rng.normal(size=3)
        truth.append((q, beta, tsl, extr))
        d = {"hand_anno": {"hand_pose": wrap(q.reshape(64)), "hand_shape": wrap(beta),
                           "hand_tsl": wrap(tsl)}, "cam_extr": wrap(extr), "cam_intr": wrap(np.eye(3)),
             "obj_anno": wrap(np.eye(4))}
        blob = torchpickle.dumps(d, protocol=4) if torch_values else pickle.dumps(d)
        (folder / f"A01001_0001_0000__2021-09-26-19-59-58__0__{16 + i}__0.pkl").write_bytes(blob)
    cam = mc.read_params(folder, "oakink", model=right)
    world = mc.read_params(folder, "oakink", model=right, camera="world")
    for i, (q, beta, tsl, extr) in enumerate(truth):
        # manotorch ManoLayer(rot_mode='quat', center_idx=0) + hand_tsl (world), then cam_extr
        v = loaders.manotorch_quat(right, q[None].astype(float), beta, 0, tips(right)) + tsl
        assert err(mesh(world, "right", right)[i], v[0]) < TOL
        assert err(mesh(cam, "right", right)[i],
                   loaders.transform(v, extr[:3, :3], extr[:3, 3])[0]) < TOL


def test_oakink_shape_and_packed(tmp_path, rng, right):
    q, beta, tsl = random_quats(rng, 1)[0], rng.normal(size=10), rng.normal(scale=0.1, size=3)
    (tmp_path / "hand_param.pkl").write_bytes(torchpickle.dumps(
        {"pose": torchpickle.Tensor(q), "shape": torchpickle.Tensor(beta),
         "tsl": torchpickle.Tensor(tsl)}))
    hands = mc.read_params(tmp_path / "hand_param.pkl", "oakink", model=right)
    expected = loaders.manotorch_quat(right, q[None], beta, 0, tips(right)) + tsl
    assert err(mesh(hands, "right", right), expected) < TOL
    # the packed layout: camera-frame axis-angle (16, 3) and the 21 joints (wrist first)
    aa = np.stack([loaders.matrix_to_aa(loaders.quat_wxyz_to_matrix(x)) for x in q])
    joints = rng.normal(size=(21, 3))
    (tmp_path / "packed.pkl").write_bytes(pickle.dumps(
        {"mano_pose": aa.astype(np.float32), "mano_shape": beta, "hand_j": joints,
         "cam_intr": np.eye(3)}))
    packed = mc.read_params(tmp_path / "packed.pkl", "oakink", model=right)
    v = loaders.manotorch_quat(right, q[None], beta, 0, tips(right)) + joints[0]
    assert err(mesh(packed, "right", right), v) < 1e-6  # float32 axis-angle in the file


# ---------------------------------------------------------------------- OakInk2
def test_oakink2(tmp_path, rng, right, left_official):
    fids = [100, 101, 103]
    raw, truth, extr = {}, {}, {}
    for f in fids:
        raw[f] = {}
        for pre in ("rh__", "lh__"):
            q, tsl, beta = random_quats(rng, 1), rng.normal(scale=0.2, size=(1, 3)), \
                rng.normal(size=(1, 10))
            raw[f].update({pre + "pose_coeffs": torchpickle.Tensor(q.astype(np.float32)),
                           pre + "tsl": torchpickle.Tensor(tsl), pre + "betas": torchpickle.Tensor(beta)})
            truth[f, pre] = (q.astype(np.float32).astype(float), tsl[0], beta[0])
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = mc.lbs.rodrigues(rng.normal(size=3)), rng.normal(size=3)
        extr[f] = m
    d = {"raw_mano": raw, "frame_id_list": fids, "cam_def": {"allocentric_top": "cam0"},
         "cam_extr": {"allocentric_top": {f: extr[f] for f in fids}}}
    (tmp_path / "seq.pkl").write_bytes(torchpickle.dumps(d, protocol=4))
    world = mc.read_params(tmp_path / "seq.pkl", "oakink2", model=right, left_model=left_official)
    cam = mc.read_params(tmp_path / "seq.pkl", "oakink2", model=right, left_model=left_official,
                         camera="allocentric_top")
    for side, pre, model in (("right", "rh__", right), ("left", "lh__", left_official)):
        assert list(world[side].frames) == [0, 1, 3]
        for i, f in enumerate(fids):
            q, tsl, beta = truth[f, pre]
            v = loaders.manotorch_quat(model, q, beta, 0, tips(model)) + tsl
            assert err(mesh(world, side, model)[i], v[0]) < TOL
            assert err(mesh(cam, side, model)[i],
                       loaders.transform(v, extr[f][:3, :3], extr[f][:3, 3])[0]) < TOL


# ---------------------------------------------------------------------- libraries
@pytest.mark.parametrize("flags", [
    dict(),  # smplx defaults: use_pca=True, num_pca_comps=6, flat_hand_mean=False
    dict(use_pca=True, num_pca_comps=12, flat_hand_mean=True),
    dict(use_pca=False, flat_hand_mean=False),
    dict(use_pca=True, num_pca_comps=45),  # smplx then reads axis-angle
])
@pytest.mark.parametrize("side", ["right", "left"])
def test_smplx(tmp_path, rng, right, left_official, flags, side):
    n = 45 if not flags.get("use_pca", True) else flags.get("num_pca_comps", 6)
    pose = rng.normal(scale=0.3, size=(T, n)) if n == 45 else pca_coeffs(rng, T, n)
    a = dict(global_orient=rng.normal(size=(T, 3)), hand_pose=pose, betas=rng.normal(size=(T, 10)),
             transl=rng.normal(scale=0.2, size=(T, 3)))
    np.savez(tmp_path / "p.npz", **a)
    model = {"right": right, "left": left_official}[side]
    hands = mc.read_params(tmp_path / "p.npz", "smplx", model=right, left_model=left_official,
                           side=side, **flags)
    expected = np.concatenate([loaders.smplx_mano(
        model, a["global_orient"][i:i + 1], pose[i:i + 1], a["betas"][i], a["transl"][i],
        use_pca=flags.get("use_pca", True), num_pca_comps=flags.get("num_pca_comps", 6),
        flat_hand_mean=flags.get("flat_hand_mean", False)) for i in range(T)])
    assert err(mesh(hands, side, model), expected) < TOL


@pytest.mark.parametrize("flags", [
    dict(),  # manopth defaults: use_pca=True, ncomps=6, flat_hand_mean=True
    dict(use_pca=True, ncomps=30, flat_hand_mean=False),
    dict(use_pca=False, flat_hand_mean=False),
    dict(use_pca=True, ncomps=10, center_idx=9),  # zero trans: centred on the middle MCP
    dict(use_pca=False, center_idx=4),  # centred on the thumb tip
])
@pytest.mark.parametrize("side", ["right", "left"])
def test_manopth(tmp_path, rng, right, left_official, flags, side):
    use_pca, n = flags.get("use_pca", True), flags.get("ncomps", 6)
    coeffs = pca_coeffs(rng, T, n) if use_pca else rng.normal(scale=0.3, size=(T, 45))
    pose = np.concatenate([rng.normal(size=(T, 3)), coeffs], 1)
    trans = np.zeros((T, 3)) if "center_idx" in flags else rng.normal(scale=0.2, size=(T, 3))
    betas = rng.normal(size=(T, 10))
    np.savez(tmp_path / "p.npz", th_pose_coeffs=pose, th_betas=betas, th_trans=trans)
    model = {"right": right, "left": left_official}[side]
    hands = mc.read_params(tmp_path / "p.npz", "manopth", model=right, left_model=left_official,
                           side=side, **flags)
    mm, _ = loaders.manopth_layer(model, pose, betas, trans, side=side, tips=tips(model),
                                  **{"ncomps": n, **flags})
    assert err(mesh(hands, side, model), mm / 1000) < TOL


def test_manopth_rot6d_root_and_rotation_matrices(tmp_path, rng, right):
    full = rng.normal(scale=0.4, size=(T, 48))
    r = np.stack([[loaders.rotation(full[t, 3 * j:3 * j + 3]) for j in range(16)] for t in range(T)])
    rot6d = np.concatenate([r[:, 0, :, 0], r[:, 0, :, 1]], 1)  # first two columns
    np.savez(tmp_path / "six.npz", pose_coeffs=np.concatenate([rot6d, full[:, 3:]], 1))
    six = mc.read_params(tmp_path / "six.npz", "manopth", model=right, use_pca=False,
                         root_rot_mode="rot6d")
    np.savez(tmp_path / "mats.npz", pose_coeffs=r)
    mats = mc.read_params(tmp_path / "mats.npz", "manopth", model=right, use_pca=False,
                          joint_rot_mode="rotmat", flat_hand_mean=False)  # rotmat: no mean
    expected = loaders.lbs(right, np.zeros(10), full)[0]
    assert err(mesh(six, "right", right), expected) < TOL
    assert err(mesh(mats, "right", right), expected) < TOL


@pytest.mark.parametrize("flags", [dict(), dict(rot_mode="quat", center_idx=0),
                                   dict(use_pca=True, ncomps=15, flat_hand_mean=False,
                                        center_idx=9)])
def test_manotorch(tmp_path, rng, right, flags):
    betas, tsl = rng.normal(size=(T, 10)), rng.normal(scale=0.2, size=(T, 3))
    if flags.get("rot_mode") == "quat":
        q = random_quats(rng, T)
        np.savez(tmp_path / "p.npz", pose_coeffs=q, betas=betas, tsl=tsl)
        expected = np.concatenate([loaders.manotorch_quat(right, q[i:i + 1], betas[i], 0,
                                                          tips(right)) for i in range(T)])
    else:
        use_pca = flags.get("use_pca", False)
        coeffs = pca_coeffs(rng, T, 15) if use_pca else rng.normal(scale=0.3, size=(T, 45))
        pose = np.concatenate([rng.normal(size=(T, 3)), coeffs], 1)
        np.savez(tmp_path / "p.npz", pose_coeffs=pose, betas=betas, tsl=tsl)
        expected = np.concatenate([loaders.manopth_layer(  # manotorch's axisang path is manopth's
            right, pose[i:i + 1], betas[i], None, use_pca=use_pca, ncomps=15,
            flat_hand_mean=flags.get("flat_hand_mean", True), center_idx=flags.get("center_idx"),
            tips=tips(right))[0] / 1000 for i in range(T)])
    hands = mc.read_params(tmp_path / "p.npz", "manotorch", model=right, **flags)
    assert err(mesh(hands, "right", right), expected + tsl[:, None]) < TOL


# ---------------------------------------------------------------------- common behaviour
def test_canonical_round_trip_and_import_notes(tmp_path, rng, right):
    p = mc.HandParams(rng.normal(size=10), rng.normal(scale=0.3, size=(T, 45)),
                      rng.normal(size=(T, 3)), rng.normal(size=(T, 3)), "left",
                      frames=np.array([0, 2, 5]))
    mc.write_params_file(tmp_path / "c.npz", p)
    back = mc.read_params(tmp_path / "c.npz")["left"]
    assert np.array_equal(back.hand_pose, p.hand_pose) and list(back.frames) == [0, 2, 5]
    np.savez(tmp_path / "s.npz", hand_pose=pca_coeffs(rng, T, 6))
    from mano_core.profiles import import_params
    imp = import_params(tmp_path / "s.npz", "smplx", model=right)
    assert any("PCA" in n for n in imp.notes)


def test_unknown_profile_and_options_are_refused(tmp_path, right):
    with pytest.raises(ValueError, match="profile: expected one of"):
        mc.read_params(tmp_path / "x", "mano-v2")
    with pytest.raises(ValueError, match="takes no option"):
        mc.read_params(tmp_path / "x", "arctic", camera="opencv")
    with pytest.raises(ValueError, match="takes no option"):
        mc.read_params(tmp_path / "x", "smplx", ncomps=6)  # manopth's name, not smplx's
    with pytest.raises(FileNotFoundError):
        mc.read_params(tmp_path / "missing.npy", "arctic")


def test_pca_that_looks_like_axis_angle_warns(tmp_path, rng, right):
    np.savez(tmp_path / "p.npz", pose_coeffs=np.concatenate(
        [np.zeros((T, 3)), rng.normal(scale=0.3, size=(T, 45))], 1))
    with pytest.warns(mc.ConventionWarning, match="look like an axis-angle pose"):
        mc.read_params(tmp_path / "p.npz", "manopth", model=right, ncomps=45)
    np.savez(tmp_path / "q.npz", pose_coeffs=np.concatenate([np.zeros((T, 3)),
                                                             pca_coeffs(rng, T, 45)], 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mc.read_params(tmp_path / "q.npz", "manopth", model=right, ncomps=45)


HOSTILE = b"cposix\nsystem\n(S'touch %s'\ntR."


def _object_npy(payload: bytes) -> bytes:
    """A .npy header for a 0-d object array followed by ``payload`` as its pickle."""
    import io
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, np.lib.format.header_data_from_array_1_0(np.array(None, dtype=object)))
    return buf.getvalue() + payload


@pytest.mark.parametrize("profile, name", [("ho3d", "0000.pkl"), ("oakink", "a.pkl"),
                                           ("oakink2", "a.pkl"), ("arctic", "x.mano.npy"),
                                           ("grab", "x.npz")])
def test_hostile_dataset_pickles_are_refused_and_nothing_runs(tmp_path, profile, name):
    import subprocess
    import sys
    import zipfile
    marker = tmp_path / "pwned"
    payload = HOSTILE % str(marker).encode()
    path = tmp_path / name
    if name.endswith(".npy"):
        path.write_bytes(_object_npy(payload))
    elif name.endswith(".npz"):
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("rhand.npy", _object_npy(payload))
            z.writestr("n_comps.npy", _object_npy(pickle.dumps(np.array(24, dtype=object))))
    else:
        path.write_bytes(payload)
    with pytest.raises(mc.ModelFormatError, match="refusing"):
        mc.read_params(path, profile)
    assert not marker.exists()
    # the payload is live: the standard unpickler runs it
    code = "import pickle,sys; pickle.loads(sys.stdin.buffer.read())"
    subprocess.run([sys.executable, "-c", code], input=payload, capture_output=True)
    assert marker.exists()
