"""Canonical parameters (mano_core.params): HandParams checks, files with one or two hands."""

import numpy as np
import pytest

import mano_core as mc
from synth import make_model


def _hand(rng, t=4, side="right"):
    return mc.HandParams(rng.normal(size=10), rng.normal(scale=0.3, size=(t, 45)),
                         rng.normal(size=(t, 3)), rng.normal(scale=0.1, size=(t, 3)), side)


def test_one_frame_arrays_gain_a_frame_axis(rng):
    h = mc.HandParams(np.zeros(10), np.ones(45), np.zeros(3), np.zeros(3))
    assert h.hand_pose.shape == (1, 45) and h.transl.shape == (1, 3) and h.num_frames == 1
    assert h.side == "right" and not h.hand_pose.flags.writeable


@pytest.mark.parametrize("change, match", [
    (dict(hand_pose=np.zeros((3, 44))), r"hand_pose: expected shape \(T, 45\)"),
    (dict(hand_pose=np.zeros((0, 45))), "hand_pose: needs at least one frame"),
    (dict(transl=np.zeros((5, 3))), r"transl: expected shape \(4, 3\)"),
    (dict(betas=np.zeros((2, 10))), r"betas: expected shape \(S,\) or \(4, S\)"),
    (dict(global_orient=np.full((4, 3), np.nan)), "global_orient: contains NaN"),
    (dict(hand_pose=[["a"] * 45] * 4), "hand_pose: expected real numbers"),
    (dict(side="up"), "side must be"),
])
def test_bad_fields_are_named(rng, change, match):
    good = _hand(rng).arrays()
    with pytest.raises(ValueError, match=match):
        mc.HandParams(**{**good, **change})


def test_mirrored_params_give_the_mirror_image(rng):
    m = make_model(3)
    h = _hand(rng)
    right = m.forward(*h.arrays().values()).vertices
    left = mc.mirror(m).forward(*h.mirrored().arrays().values()).vertices
    assert h.mirrored().side == "left"
    np.testing.assert_allclose(left, right * [-1, 1, 1], atol=1e-14)
    assert np.abs(right).max() > 0.01


def test_file_round_trip_one_and_two_hands(rng, tmp_path):
    r, l = _hand(rng), _hand(rng, side="left")
    one = mc.write_params_file(tmp_path / "one.npz", l)
    back = mc.read_params_file(one)
    assert list(back) == ["left"]
    for k, v in l.arrays().items():
        np.testing.assert_array_equal(getattr(back["left"], k), v)
    both = mc.read_params_file(mc.write_params_file(tmp_path / "two.npz",
                                                    {"right": r, "left": l}))
    assert sorted(both) == ["left", "right"]
    np.testing.assert_array_equal(both["right"].hand_pose, r.hand_pose)
    np.testing.assert_array_equal(both["left"].transl, l.transl)


def test_todays_one_hand_file_is_a_right_hand(rng, tmp_path):
    h = _hand(rng)
    np.savez(tmp_path / "old.npz", **h.arrays())
    back = mc.read_params_file(tmp_path / "old.npz")
    assert list(back) == ["right"]
    np.testing.assert_array_equal(back["right"].betas, h.betas)


@pytest.mark.parametrize("arrays, match", [
    (dict(betas=np.zeros(10), hand_pose=np.zeros((2, 45)), global_orient=np.zeros((2, 3))),
     r"missing arrays \['transl'\]"),
    (dict(right_betas=np.zeros(10), right_hand_pose=np.zeros((2, 45)),
          right_global_orient=np.zeros((2, 3))), r"missing arrays \['right_transl'\]"),
    (dict(betas=np.zeros(10), hand_pose=np.zeros((2, 45)), global_orient=np.zeros((2, 3)),
          transl=np.zeros((3, 3))), r"transl: expected shape \(2, 3\)"),
    (dict(betas=np.zeros(10), hand_pose=np.zeros((2, 45)), global_orient=np.zeros((2, 3)),
          transl=np.zeros((2, 3)), side=np.array("middle")), "side: side must be"),
    (dict(betas=np.zeros(10), hand_pose=np.zeros((2, 45)), global_orient=np.zeros((2, 3)),
          transl=np.zeros((2, 3)), right_betas=np.zeros(10)), "mixes one-hand keys"),
    (dict(other=np.zeros(3)), "no MANO parameters"),
])
def test_bad_files_name_the_problem(tmp_path, arrays, match):
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(mc.ModelFormatError, match=match):
        mc.read_params_file(tmp_path / "bad.npz")


def test_frame_limit_and_non_files(tmp_path):
    h = mc.HandParams.rest(num_frames=12)
    mc.write_params_file(tmp_path / "long.npz", h)
    with pytest.raises(mc.ModelFormatError, match="12 frames, more than the limit of 10"):
        mc.read_params_file(tmp_path / "long.npz", max_frames=10)
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(mc.ModelFormatError, match="not a readable .npz"):
        mc.read_params_file(tmp_path / "text.npz")
    with pytest.raises(FileNotFoundError):
        mc.read_params_file(tmp_path / "missing.npz")
