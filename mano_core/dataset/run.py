"""Making a dataset: settings, the output folder and its manifest, shards as Ray tasks.

Every shard is an independent task done by a worker (a Ray actor holding the model and, when
rendering, one Blender session). Without an address Ray starts on this machine; with one it
joins that cluster as it is (the cluster's nodes need ``mano-hands[dataset]`` installed and
``DIR`` on storage they share). A finished shard exists under its final name only, so a re-run
with ``resume`` skips it; a failed task is retried (a new worker if the old one died).
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..default import default_model
from ..fileio import check_output_dir
from ..mirror import mirror
from ..naming import KEYPOINT_NAMES
from . import shards
from .labels import LabelMaker, visibility
from .sampling import SamplingConfig

__all__ = ["make_settings", "label_maker", "Worker", "prepare_output", "run", "regenerate",
           "MAX_ATTEMPTS"]

MAX_ATTEMPTS = 3  # tries of one shard before the run fails


class SettingsError(ValueError):
    """Settings that cannot make a dataset, or a folder that holds another one."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def make_settings(n: int, *, sides=("right",), render: bool = True, resolution: int = 256,
                  samples: int = 16, seed: int = 0, shard_size: int = 1000,
                  vertices: bool = False, model: str | None = None,
                  poses: str | None = None) -> dict:
    """The settings of a dataset (what its content depends on), checked; JSON-ready.

    model : a model file (a right or left model; the other hand is its mirror), or None for
    the bundled hand. poses : a canonical parameters file whose hand poses replace the PCA
    prior (its right or left hand, mirrored for the other side).
    """
    if int(n) <= 0:
        raise SettingsError(f"--n: the number of samples must be positive, got {n}")
    if not 1 <= int(shard_size) <= 1_000_000:
        raise SettingsError(f"--shard-size: expected 1..1000000, got {shard_size}")
    if not 1 <= int(samples) <= 65536:
        raise SettingsError(f"--samples: expected 1..65536, got {samples}")
    try:
        cfg = SamplingConfig(sides=tuple(sides), resolution=int(resolution))
    except ValueError as e:
        raise SettingsError(str(e)) from None
    settings = {"n": int(n), "sides": list(cfg.sides), "render": bool(render),
                "resolution": cfg.resolution, "samples": int(samples), "seed": int(seed),
                "shard_size": int(shard_size), "vertices": bool(vertices),
                "model": None, "poses": None, "sampling": cfg.to_dict()}
    if not 0 <= settings["seed"] < 2**63:
        raise SettingsError(f"--seed: expected 0 <= seed < 2**63, got {seed}")
    for key, path in (("model", model), ("poses", poses)):
        if path:
            p = Path(path).expanduser().resolve()
            if not p.is_file():
                raise SettingsError(f"--{key}: no such file: {path}")
            settings[key] = {"path": str(p), "sha256": _sha256(p)}
    label_maker(settings)  # loads the model and the poses: bad files fail here
    return settings


def _models(settings: dict) -> dict:
    from ..formats import load

    spec = settings["model"]
    if spec is None:
        base = default_model("right")
    else:
        try:
            base = load(spec["path"])
        except (ValueError, OSError) as e:
            raise SettingsError(f"--model: {spec['path']}: {e}") from None
    return {s: base if base.side == s else mirror(base) for s in settings["sides"]}


def _poses(settings: dict) -> dict | None:
    from ..params import read_params_file

    spec = settings["poses"]
    if spec is None:
        return None
    try:
        hands = read_params_file(spec["path"])
    except (ValueError, OSError) as e:
        raise SettingsError(f"--poses: {e}") from None
    out = {}
    for side in settings["sides"]:
        h = hands.get(side) or next(iter(hands.values())).mirrored()
        out[side] = np.asarray(h.hand_pose)
    return out


def label_maker(settings: dict) -> LabelMaker:
    """The :class:`LabelMaker` of a dataset's settings."""
    cfg = SamplingConfig(**{k: tuple(v) if isinstance(v, list) else v
                            for k, v in settings["sampling"].items()})
    models = _models(settings)
    try:
        return LabelMaker(cfg, settings["seed"], models, _poses(settings), settings["vertices"])
    except ValueError as e:
        raise SettingsError(f"--model: {e}") from None


class Worker:
    """Makes shards of one dataset: the labels, and the renders in one Blender session."""

    def __init__(self, settings: dict, out: str, threads: int = 0) -> None:
        self.settings, self.out, self.threads = settings, Path(out), int(threads)
        self.maker = label_maker(settings)
        self.session = None

    def renderer(self):
        if self.session is None:
            from .render import RenderSession

            st = self.settings
            self.session = RenderSession(self.maker.models, st["resolution"], st["samples"],
                                         self.threads)
        return self.session

    def make(self, start: int, stop: int):
        """Labels of samples ``start .. stop - 1``, their visibility and (rendered) images."""
        lab = self.maker(np.arange(start, stop))
        visible = {s: h.in_frame for s, h in lab.hands.items()}
        images = None
        if self.settings["render"]:
            session = self.renderer()
            images = {"image": [], "depth": [], "mask": []}
            visible = {s: np.zeros_like(v) for s, v in visible.items()}
            for row in range(len(lab)):
                r = session.render(lab, row)
                for s in visible:
                    visible[s][row] = visibility(lab, row, s, r["depth"], r["mask"],
                                                 self.maker.tolerances[s])
                images["image"].append(r["image_png"])
                images["depth"].append(shards.encode_depth(r["depth"]))
                images["mask"].append(shards.encode_png(r["mask"]))
        return lab, visible, images

    def shard(self, k: int) -> tuple[int, int, float]:
        """Make and write shard ``k``; returns (k, samples, seconds)."""
        t = time.perf_counter()
        _, start, stop = shards.shard_ranges(self.settings["n"], self.settings["shard_size"])[k]
        table = shards.labels_table(*self.make(start, stop))
        shards.write_shard(self.out / shards.shard_name(k), table)
        return k, stop - start, time.perf_counter() - t


def manifest(settings: dict, command: list[str] | None, done: int) -> dict:
    """The manifest of a dataset: settings, counts, conventions, the command line."""
    num = len(shards.shard_ranges(settings["n"], settings["shard_size"]))
    model = settings["model"]["path"] if settings["model"] else "bundled synthetic hand"
    return {
        "format": shards.FORMAT, "version": shards.VERSION,
        "settings": settings,
        "counts": {"samples": settings["n"], "shards": num, "finished_shards": done,
                   "hands_per_sample": len(settings["sides"])},
        "complete": done == num,
        "model": model,
        "command": command,
        "software": {"mano_hands": __version__, "numpy": np.__version__,
                     "python": sys.version.split()[0]},
        "conventions": {
            "units": "metres, radians",
            "params": "canonical MANO per hand in the world frame: betas, hand_pose (45, "
                      "axis-angle of joints 1..15, no mean added), global_orient (about the "
                      "wrist joint), transl",
            "camera": "pinhole; K (3, 3) pixels; extrinsics (4, 4) world -> camera, OpenCV "
                      "axes x right, y down, z forward",
            "pixels": "origin at the top-left corner of the top-left pixel",
            "keypoint_order": list(KEYPOINT_NAMES),
            "keypoints_3d": "camera frame", "vertices": "camera frame, float32",
            "box": "x0, y0, x1, y1 pixels of the projected mesh",
            "visible": ("inside the image, on the hand's own mask pixel, and the surface "
                        "there at most the keypoint's tolerance in front of it"
                        if settings["render"] else "inside the image (no render: no occlusion)"),
            "mask": {"0": "background", "1": "right hand", "2": "left hand"},
            "depth": f"16-bit PNG, metres = value * {shards.DEPTH_SCALE:g}, 0 = background; "
                     "distance along the optical axis",
            "image": "8-bit sRGB PNG (Cycles CPU, denoised)",
        },
        "shard_pattern": "shard-{:06d}.parquet",
    }


def prepare_output(out: str | os.PathLike, settings: dict, *, resume: bool,
                   command: list[str] | None = None, write: bool = True) -> set[int]:
    """Check ``out`` and (with ``write``) write its manifest; returns the shards already finished.

    A folder holding a manifest is refused unless ``resume`` and its settings are the same;
    a non-empty folder without one is refused. Nothing is written before the checks pass.
    """
    out = Path(out)
    try:
        check_output_dir(out)
    except OSError as e:
        raise SettingsError(f"--out: {e}") from None
    done: set[int] = set()
    if (out / shards.MANIFEST).exists():
        try:
            old = shards.read_manifest(out)
        except ValueError as e:
            raise SettingsError(f"--out: {e}") from None
        if old.get("settings") != settings:
            diff = sorted(k for k in set(settings) | set(old.get("settings", {}))
                          if settings.get(k) != old.get("settings", {}).get(k))
            raise SettingsError(f"--out: {out} holds another dataset (settings differ in: "
                                f"{', '.join(diff)}); use a new folder")
        if not resume:
            raise SettingsError(f"--out: {out} already holds this dataset; pass --resume to "
                                "finish it")
        done = shards.finished_shards(out)
    elif out.is_dir() and any(out.iterdir()):
        raise SettingsError(f"--out: {out} is not empty and holds no dataset manifest")
    if not write:
        return done
    out.mkdir(parents=True, exist_ok=True)
    for tmp in shards.stale_temporaries(out):
        tmp.unlink()
    shards.write_manifest(out, manifest(settings, command, len(done)))
    return done


def run(settings: dict, out: str | os.PathLike, *, workers: int | None = None,
        address: str | None = None, resume: bool = False, progress: bool = True,
        command: list[str] | None = None) -> dict:
    """Make the dataset of ``settings`` in ``out`` with Ray; returns counts and timings.

    workers : number of workers (default: the CPUs Ray sees). Uses an already initialised Ray
    session as it is; else starts one (local, or ``address``) and shuts it down at the end.
    """
    ray = _ray()
    prepare_output(out, settings, resume=resume, write=False)  # refuse before Ray starts
    started = not ray.is_initialized()
    if started:
        kwargs = dict(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers or os.cpu_count(), **kwargs)
    t0 = time.perf_counter()
    try:
        done = prepare_output(out, settings, resume=resume, command=command)
        ranges = shards.shard_ranges(settings["n"], settings["shard_size"])
        todo = [k for k, _, _ in ranges if k not in done]
        count = _schedule(ray, settings, str(out), todo, ranges, workers, progress)
    finally:
        if started:
            ray.shutdown()
    seconds = time.perf_counter() - t0
    shards.write_manifest(Path(out), manifest(settings, command, len(ranges)))
    return {"samples": count, "shards": len(todo), "skipped_shards": len(done),
            "seconds": seconds}


def _schedule(ray, settings, out, todo, ranges, workers, progress) -> int:
    from tqdm import tqdm

    cpus = int(ray.cluster_resources().get("CPU", 1))
    k = max(1, min(workers or cpus, len(todo))) if todo else 0
    threads = max(1, cpus // max(k, 1)) if settings["render"] else 1
    remote = ray.remote(num_cpus=1)(Worker)
    actors = [remote.remote(settings, out, threads) for _ in range(k)]
    size = {s: b - a for s, a, b in ranges}
    queue = list(reversed(todo))
    attempts = {s: 0 for s in todo}
    running = {}
    count = 0
    bar = tqdm(total=settings["n"], initial=sum(size.values()) - sum(size[s] for s in todo),
               unit="samples", disable=not progress, smoothing=0.1, dynamic_ncols=True)
    try:
        def submit(actor):
            s = queue.pop()
            attempts[s] += 1
            running[actor.shard.remote(s)] = (actor, s)
        for actor in actors:
            if queue:
                submit(actor)
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            ref = ready[0]
            actor, s = running.pop(ref)
            try:
                _, n, _ = ray.get(ref)
            except ray.exceptions.RayActorError:
                actor = _retry(remote, actors, actor, s, attempts, queue, settings, out,
                               threads)
            except ray.exceptions.RayTaskError as e:
                _retry(None, actors, actor, s, attempts, queue, settings, out, threads, e)
            else:
                count += n
                bar.update(n)
            if queue:
                submit(actor)
    finally:
        bar.close()
        for actor in actors:
            ray.kill(actor)
    return count


def _retry(remote, actors, actor, s, attempts, queue, settings, out, threads, error=None):
    """Queue shard ``s`` again (or fail after MAX_ATTEMPTS); a dead worker is replaced."""
    if attempts[s] >= MAX_ATTEMPTS:
        raise RuntimeError(f"shard {s} failed {attempts[s]} times; last error: "
                           f"{error or 'its worker died'}")
    queue.append(s)
    if remote is not None:  # the actor died: start another in its place
        actors.remove(actor)
        actor = remote.remote(settings, out, threads)
        actors.append(actor)
    return actor


def _ray():
    from ._extra import require

    require("tqdm")
    return require("ray")


def regenerate(settings: dict, index: int, worker: Worker | None = None) -> dict:
    """Sample ``index`` of the dataset of ``settings``, made alone, as :func:`read_dataset`
    gives it (images encoded and decoded as stored)."""
    from .reader import sample_dicts

    worker = worker or Worker(settings, ".")
    table = shards.labels_table(*worker.make(index, index + 1))
    return next(sample_dicts(table, tuple(settings["sides"]), settings["render"]))
