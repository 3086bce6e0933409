"""audit(left, right) and the CLI audit: detect the official left file's defect and fix it."""

import numpy as np
import pytest

import mano_core as mc
from synth import make_model


def defective_left(right):
    """Like the official MANO_LEFT.pkl: shapedirs not mirrored in x (smplx issue 48)."""
    good = mc.mirror(right)
    sd = np.array(good.shapedirs)
    sd[:, 0, :] *= -1
    return good.replace(shapedirs=sd)


def test_mirror_audits_clean(model):
    rep = mc.audit(mc.mirror(model), model)
    assert rep.ok, rep.text()
    assert "left == mirror(right)" in rep.text()


def test_detects_the_shapedirs_defect(model):
    rep = mc.audit(defective_left(model), model)
    assert not rep.ok
    assert rep.bad_fields() == ["shapedirs"]
    note = {f.field: f.note for f in rep.fields}["shapedirs"]
    assert "x-components not mirrored" in note and "MANO_LEFT" in note
    fixed = rep.fixed()
    assert mc.audit(fixed, model).ok
    np.testing.assert_array_equal(fixed.shapedirs, mc.mirror(model).shapedirs)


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
