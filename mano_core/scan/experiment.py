"""The seed's evaluation (MANO supplementary, Sec. 2) on the synthetic scan benchmark.

Three models are fitted to every held-out scan (both hands; a left scan is mirrored and
fitted with the right model, which is fitting ``mirror(model)`` to it) for each number of
pose components k (0 = the full 45-D pose space, as in the seed's plots):

- ``initial``: the bundled hand without its pose blend shapes (template, weights, joint
  regressor, shape space and pose PCA as bundled) — the model before training;
- ``right_only``: trained on the right hands' registrations only;
- ``augmented``: trained on the right hands' and the mirrored left hands' registrations.

Training alternates, ``rounds`` times, fitting the current model to every registration
(vertex to vertex) and :func:`~.train.train_model` from the initial model. The score is the
mean scan-to-mesh distance over the test scans, in mm. Each scan is fitted from an unknown
placement in the full pose space; the k-component fits start from that fit (its pose
projected on the first k components). The model error (:func:`model_error`) separates what
the models can represent from scanner noise and fitting failures.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..default import default_model
from ..formats import save
from ..mirror import mirror, mirror_points
from ..model import HandModel
from .benchmark import Config, Dataset, make_dataset
from .fit import fit_scan
from .train import Registrations, fit_registrations, mirror_augment, train_model

__all__ = ["FULL", "QUICK", "Experiment", "initial_model", "run", "train_variant"]

MODELS = ("initial", "right_only", "augmented")
#: The seed's full-space figures (mm): Fig. 2 right-only and augmented, Fig. 3 before/after.
SEED_FIGURES = {"fig2": {"right_only": 1.05, "augmented": 0.93},
                "fig3": {"initial": 2.90, "trained": 1.01}}


@dataclass(frozen=True)
class Experiment:
    """What to run: the dataset, the k values (0 = full space), training rounds."""

    data: Config = field(default_factory=Config)
    ks: tuple = (0, 1, 2, 4, 6, 8, 10, 12, 15, 20, 25, 30, 35, 40, 45)
    rounds: int = 2


FULL = Experiment()
QUICK = Experiment(Config(train_subjects=6, test_subjects=3, train_poses=8, test_poses=1,
                          points=1500), ks=(0, 2, 6, 15), rounds=1)


def initial_model() -> HandModel:
    """The model before training: the bundled hand without pose blend shapes."""
    m = default_model("right")
    return m.replace(posedirs=np.zeros_like(m.posedirs), name="initial (bundled hand, "
                     "no pose blend shapes)")


def train_variant(initial: HandModel, data: Dataset, augmented: bool, rounds: int,
                  log=print) -> HandModel:
    """Train from the training registrations: right hands only, or with the left ones
    mirrored (:func:`~.train.mirror_augment`)."""
    model = initial
    for r in range(rounds):
        t0 = time.perf_counter()
        regs = fit_registrations(model, data.train_right, data.train_subject)
        if augmented:
            left = fit_registrations(mirror(model), data.train_left, data.train_subject)
            regs = Registrations.concat(regs, mirror_augment(left))
        model = train_model(initial, regs)
        log(f"  round {r + 1}: {len(regs)} registrations fitted and trained "
            f"({time.perf_counter() - t0:.1f} s)")
    return model


def evaluate(model: HandModel, data: Dataset, ks, log=print) -> dict:
    """Mean s2m (mm) over the test scans for each k, overall and per side."""
    per_scan = np.zeros((len(data.test_scans), len(ks)))
    for i, (scan, side) in enumerate(zip(data.test_scans, data.test_sides)):
        pts = scan if side == "right" else mirror_points(scan)
        full = fit_scan(model, pts, seed=i)
        for j, k in enumerate(ks):
            res = full if k == 0 else fit_scan(model, pts, n_components=k, init=full, seed=i)
            per_scan[i, j] = res.s2m.mean() * 1e3
    sides = np.array(data.test_sides)
    out = {"k": [int(k) for k in ks], "s2m_mm": per_scan.mean(0).round(4).tolist()}
    for side in ("right", "left"):
        out[f"s2m_mm_{side}"] = per_scan[sides == side].mean(0).round(4).tolist()
    out["s2m_mm_per_scan"] = per_scan.round(4).tolist()
    return out


def model_error(model: HandModel, data: Dataset) -> dict:
    """How far the model's space is from the test hands, without scanner noise or fitting
    failures: each test scan's true surface (a mesh in the template's topology) fitted vertex
    to vertex in the full pose space; the mean vertex distance in mm, per side."""
    out = {}
    for side in ("right", "left"):
        meshes = [m for m, s in zip(data.test_meshes, data.test_sides) if s == side]
        if not meshes:
            continue
        meshes = np.stack(meshes)
        if side == "left":
            meshes = mirror_points(meshes)
        regs = fit_registrations(model, meshes, np.arange(len(meshes)))
        fitted = model.forward(regs.betas, regs.hand_pose, regs.global_orient,
                               regs.transl).vertices
        out[side] = round(float(np.linalg.norm(fitted - meshes, axis=-1).mean() * 1e3), 4)
    return out


def run(exp: Experiment, log=print, save_models=None) -> dict:
    """Generate the data, train both variants, evaluate the three models: results.json.

    save_models : a folder to write the three models into (``<name>.npz``), or None.
    """
    t0 = time.perf_counter()
    data = make_dataset(exp.data)
    log(f"dataset: {len(data.train_right)} registrations per side, {len(data.test_scans)} "
        f"test scans ({time.perf_counter() - t0:.1f} s)")
    initial = initial_model()
    models = {"initial": initial}
    for name, aug in (("right_only", False), ("augmented", True)):
        log(f"training {name}")
        models[name] = train_variant(initial, data, aug, exp.rounds, log)
    results = {"models": {}, "dataset": data.summary(),
               "experiment": {"ks": list(exp.ks), "rounds": exp.rounds,
                              "config": asdict(exp.data)},
               "seed_figures_mm": SEED_FIGURES}
    for name in MODELS:
        t1 = time.perf_counter()
        results["models"][name] = evaluate(models[name], data, exp.ks, log)
        r = results["models"][name]
        r["model_error_mm"] = model_error(models[name], data)
        if save_models is not None:
            save(models[name], Path(save_models) / f"{name}.npz")
        log(f"{name}: full space {r['s2m_mm'][0]:.3f} mm (right {r['s2m_mm_right'][0]:.3f}, "
            f"left {r['s2m_mm_left'][0]:.3f}); model error {r['model_error_mm']} mm "
            f"({time.perf_counter() - t1:.1f} s)")
    results["seconds"] = round(time.perf_counter() - t0, 1)
    return results
