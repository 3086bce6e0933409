"""The fast evaluation path (mano_core.engine): other kinematic trees, reused buffers, threads."""

import copy
import pickle
import threading

import numpy as np
import pytest

import reference as ref
from synth import make_model, random_params


def _check_against_reference(m, p, atol=1e-12):
    out = m.forward(**p)
    for b in range(len(p["hand_pose"])):
        v, j = ref.forward(m, p["betas"][b], p["hand_pose"][b], p["global_orient"][b],
                           p["transl"][b])
        np.testing.assert_allclose(out.vertices[b], v, rtol=0, atol=atol)
        np.testing.assert_allclose(out.joints[b], j, rtol=0, atol=atol)


@pytest.mark.parametrize("parents", [
    [-1] + list(range(15)),  # one long chain: a single joint per level
    [-1, 0, 0, 1, 1, 2, 3, 0, 7, 5, 9, 4, 11, 6, 13, 8],  # uneven levels, parents gathered
])
def test_other_kinematic_trees(parents, rng):
    m = make_model(3).replace(parents=np.array(parents))
    assert not m._engine.finger_major
    _check_against_reference(m, random_params(rng, 3))
    _check_against_reference(m, {k: v[:1] for k, v in random_params(rng, 1).items()})


def test_weights_not_summing_to_one_add_transl_after(rng):
    m = make_model(4)
    m = m.replace(weights=m.weights * (1 + 5e-6))  # still valid (rows within 1e-4 of 1)
    assert not m._engine.fold_transl
    _check_against_reference(m, random_params(rng, 2))
    p = {k: v[0] for k, v in random_params(rng, 1).items()}
    v, j = ref.forward(m, p["betas"], p["hand_pose"], p["global_orient"], p["transl"])
    np.testing.assert_allclose(m.forward(**p).vertices, v, rtol=0, atol=1e-12)


def test_reused_buffers_forget_the_previous_call(model, rng):
    p = {k: v[0] for k, v in random_params(rng, 1).items()}
    model.forward(**p)  # fills the kept one-hand buffers
    again = model.forward(None, p["hand_pose"])
    fresh = make_model(0).forward(None, p["hand_pose"])
    np.testing.assert_array_equal(again.vertices, fresh.vertices)
    np.testing.assert_array_equal(again.joints, fresh.joints)
    # results are new arrays, not views of the buffers
    first = model.forward(**p)
    kept = first.vertices.copy()
    model.forward(None, np.zeros(45))
    np.testing.assert_array_equal(first.vertices, kept)


def test_non_finite_input_in_a_later_chunk(model, rng):
    p = random_params(rng, 100)
    p["transl"][90, 1] = np.inf
    with pytest.raises(ValueError, match="transl: contains NaN or infinite"):
        model.forward(**p)


def _same_results_in_threads(model, param_sets, iterations, threads=4) -> list:
    """Indices of ``param_sets`` whose forward differed from the single-threaded result when
    ``threads`` threads evaluated them in turn, ``iterations`` times each."""
    expected = [model.forward(**p).vertices for p in param_sets]
    errors = []

    def work(offset):
        for it in range(iterations):
            i = (it + offset) % len(param_sets)
            if not np.array_equal(model.forward(**param_sets[i]).vertices, expected[i]):
                errors.append(i)

    pool = [threading.Thread(target=work, args=(k,)) for k in range(threads)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    return errors


def test_threads_share_a_model(model, rng):
    """Single hands: the per-thread one-hand buffers."""
    params = [{k: v[0] for k, v in random_params(rng, 1).items()} for _ in range(8)]
    assert _same_results_in_threads(model, params, 200) == []


def test_threads_share_a_model_on_batches(model, rng):
    """Batches of 64 (kept per-thread chunk buffers) and 100 (a chunk and a remainder)."""
    batches = [random_params(rng, b) for b in (64, 100, 64, 100)]
    assert _same_results_in_threads(model, batches, 40) == []


def test_model_pickles_and_copies_after_use(model, rng):
    p = random_params(rng, 2)
    before = model.forward(**p).vertices
    for other in (pickle.loads(pickle.dumps(model)), copy.deepcopy(model)):
        np.testing.assert_array_equal(other.forward(**p).vertices, before)


def test_no_shape_components_and_empty_batch(rng):
    m = make_model(5, num_betas=0)
    p = random_params(rng, 2, num_betas=0)
    _check_against_reference(m, p)
    out = m.forward(None, np.zeros((0, 45)))
    assert out.vertices.shape == (0, m.num_verts, 3) and out.joints.shape == (0, 16, 3)


def test_coordinate_major_vertices(model, rng):
    """``coordinate_major=True`` gives the same numbers as (B, 3, V), batched and single, with
    translation added either way (weights off 1 take the add-after path)."""
    for m in (model, model.replace(weights=np.asarray(model.weights) * (1 + 5e-6))):
        for b in (None, 1, 70):
            p = random_params(rng, 1 if b is None else b)
            if b is None:
                p = {k: v[0] for k, v in p.items()}
            ref = m.forward(**p)
            got = m.forward(**p, coordinate_major=True)
            np.testing.assert_array_equal(np.swapaxes(got.vertices, -1, -2), ref.vertices)
            np.testing.assert_array_equal(got.keypoints, ref.keypoints)
            np.testing.assert_array_equal(got.joints, ref.joints)

