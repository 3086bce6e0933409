"""audit(left, right) and the CLI audit: detect the official left file's defect and fix it."""

import numpy as np
import pytest

import mano_core as mc
from synth import make_model


def left_by_hand(right):
    """The left hand of the seed's Sec. 1 written out element by element in the test (not
    ``mc.mirror``): x negated in template and shape blend shapes; each pose blend shape
    P[v, a, 9k + 3i + j] times m_a m_i m_j with m = (-1, 1, 1); faces re-wound; PCA per joint
    (x kept, y and z negated)."""
    m = (-1.0, 1.0, 1.0)
    pd = np.array(right.posedirs)
    for a in range(3):
        for f in range(135):
            i, j = divmod(f % 9, 3)
            pd[:, a, f] *= m[a] * m[i] * m[j]
    aa = np.array([1.0, -1.0, -1.0] * 15)
    return mc.HandModel(
        v_template=np.array(right.v_template) * m, shapedirs=np.array(right.shapedirs) * np.array(m)[:, None],
        posedirs=pd, J_regressor=right.J_regressor, weights=right.weights, parents=right.parents,
        faces=np.array(right.faces)[:, ::-1], hands_components=np.array(right.hands_components) * aa,
        hands_mean=np.array(right.hands_mean) * aa, side="left")


def defective_left(right):
    """Like the official MANO_LEFT.pkl: shapedirs not mirrored in x (smplx issue 48)."""
    good = left_by_hand(right)
    sd = np.array(good.shapedirs)
    sd[:, 0, :] *= -1
    return good.replace(shapedirs=sd)


def test_left_built_by_hand_audits_clean(model):
    rep = mc.audit(left_by_hand(model), model)
    assert rep.ok, rep.text()
    assert "left == mirror(right)" in rep.text()


def test_one_wrong_pose_sign_is_caught(model):
    left = left_by_hand(model)
    pd = np.array(left.posedirs)
    pd[:, 1, 9 * 4 + 1] *= -1  # one feature of one joint, y output: an unmirrored block entry
    rep = mc.audit(left.replace(posedirs=pd), model)
    assert rep.bad_fields() == ["posedirs"]


def test_detects_the_shapedirs_defect(model):
    bad = defective_left(model)
    rep = mc.audit(bad, model)
    assert not rep.ok
    assert rep.bad_fields() == ["shapedirs"]
    note = {f.field: f.note for f in rep.fields}["shapedirs"]
    assert "x-components not mirrored" in note and "MANO_LEFT" in note
    fixed = rep.fixed()
    assert mc.audit(fixed, model).ok
    # the fix negates exactly the x-components of the defective file and keeps all else
    want = np.array(bad.shapedirs)
    want[:, 0, :] *= -1
    np.testing.assert_array_equal(fixed.shapedirs, want)
    for f in ("v_template", "posedirs", "faces", "hands_components", "weights"):
        np.testing.assert_array_equal(getattr(fixed, f), getattr(bad, f))


def test_faces_in_other_order_are_fine_but_unreversed_winding_is_not(model):
    left = mc.mirror(model)
    rng = np.random.default_rng(0)
    shuffled = np.roll(left.faces[rng.permutation(len(left.faces))], 1, axis=1)
    assert mc.audit(left.replace(faces=shuffled), model).ok
    rep = mc.audit(left.replace(faces=model.faces), model)
    assert rep.bad_fields() == ["faces"]
    assert "winding" in {f.field: f.note for f in rep.fields}["faces"]


def test_other_differences_are_reported(model):
    left = mc.mirror(model)
    w = np.array(left.weights)
    w[0] = np.roll(w[0], 1)
    rep = mc.audit(left.replace(weights=w, v_template=model.v_template), model)
    assert set(rep.bad_fields()) == {"weights", "v_template"}


def test_audit_needs_left_and_right(model):
    with pytest.raises(ValueError, match="left and a right"):
        mc.audit(model, model)
