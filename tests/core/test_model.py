"""HandModel validation: each bad field raises ModelFormatError naming it."""

import dataclasses

import numpy as np
import pytest

import mano_core as mc
from synth import make_model


def fields(m):
    return {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}


def bad(m, **changes):
    d = fields(m)
    d.update(changes)
    return d


@pytest.mark.parametrize("change, match", [
    (lambda m: dict(v_template=m.v_template[:, :2]), "v_template"),
    (lambda m: dict(shapedirs=m.shapedirs[:-1]), "shapedirs"),
    (lambda m: dict(posedirs=m.posedirs[:, :, :134]), "posedirs"),
    (lambda m: dict(J_regressor=m.J_regressor[:15]), "J_regressor"),
    (lambda m: dict(weights=m.weights[:, :15]), "weights"),
    (lambda m: dict(weights=m.weights * 2), "weights: rows must sum to 1"),
    (lambda m: dict(parents=np.r_[0, m.parents[1:]]), "parents"),
    (lambda m: dict(parents=np.r_[-1, 2, m.parents[2:]]), "parents"),
    (lambda m: dict(faces=m.faces + m.num_verts), "faces"),
    (lambda m: dict(faces=m.faces.astype(float) + 0.5), "faces"),
    (lambda m: dict(hands_components=m.hands_components[:10]), "hands_components"),
    (lambda m: dict(hands_mean=np.zeros(44)), "hands_mean"),
    (lambda m: dict(side="up"), "side"),
    (lambda m: dict(tip_vertex_ids=np.array([1, 2, 3])), "tip_vertex_ids"),
    (lambda m: dict(v_template=np.where(np.arange(m.num_verts)[:, None] == 3, np.nan,
                                        m.v_template)), "v_template: contains NaN"),
    (lambda m: dict(posedirs=np.full(m.posedirs.shape, np.inf)), "posedirs: contains NaN"),
    (lambda m: dict(shapedirs="not an array"), "shapedirs"),
    (lambda m: dict(v_template=m.v_template + 1e-9j), "v_template: expected real numbers"),
    (lambda m: dict(faces=m.faces[(m.faces != 5).all(axis=1)]),
     "faces: 1 vertices belong to no face \\(first: 5\\)"),
])
def test_bad_field_is_named(change, match):
    m = make_model(0)
    with pytest.raises(mc.ModelFormatError, match=match):
        mc.HandModel(**bad(m, **change(m)))


def test_model_format_error_is_value_error():
    assert issubclass(mc.ModelFormatError, ValueError)


def test_construction_copies_inputs():
    m = make_model(0)
    arr = np.array(m.v_template)
    m2 = mc.HandModel(**bad(m, v_template=arr))
    arr[0, 0] = 99.0
    assert m2.v_template[0, 0] != 99.0


def test_rest_joints_and_shaped_vertices(rng):
    m = make_model(1)
    b = rng.normal(size=10)
    vs = m.shaped_vertices(b)
    np.testing.assert_allclose(vs, m.v_template + m.shapedirs @ b, atol=1e-14)
    np.testing.assert_allclose(m.rest_joints(b), m.J_regressor @ vs, atol=1e-14)
    assert m.rest_joints(np.stack([b, b])).shape == (2, 16, 3)


def _pruned_row(row, k, floor):
    """Reference pruning of one weight row, in plain Python: the k largest, those >= floor
    (at least the largest), rescaled to sum to 1."""
    order = sorted(range(len(row)), key=lambda j: -row[j])
    keep = [j for j in order[:k] if row[j] >= floor] or [order[0]]
    total = sum(row[j] for j in keep)
    return [row[j] / total if j in keep else 0.0 for j in range(len(row))]


def test_prune_weights(rng):
    m = make_model(2)  # dense Dirichlet weights
    p = mc.prune_weights(m, max_influences=4, min_weight=1e-3)
    want = np.array([_pruned_row(list(r), 4, 1e-3) for r in np.asarray(m.weights)])
    np.testing.assert_allclose(p.weights, want, rtol=0, atol=1e-15)
    assert (np.count_nonzero(m.weights, axis=1) > 4).all()  # the input really is dense
    assert np.count_nonzero(p.weights, axis=1).max() <= 4
    np.testing.assert_array_equal(p.v_template, m.v_template)  # only the weights change
    for bad_k, bad_min in ((0, 0.0), (17, 0.0), (4, 0.3)):
        with pytest.raises(ValueError):
            mc.prune_weights(m, bad_k, bad_min)
