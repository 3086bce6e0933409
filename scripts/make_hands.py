"""Build rigged MANO hands headless and export them to glTF (.glb), FBX and .blend.

Runs with the ``bpy`` wheel or inside Blender 4.2 or newer::

    python scripts/make_hands.py --hands both --formats glb,fbx --out out
    blender -b --python scripts/make_hands.py -- --hands both --formats glb,fbx --out out

Arguments
---------
--model PATH     MANO model (.pkl or .npz); default: the bundled synthetic hand.
--hands SIDE     right | left | both (default both).
--betas B*10     ten shape coefficients in [-10, 10] (default zeros, or the poses file's
                 betas; given with --poses they replace the file's betas, which is logged).
--poses FILE     canonical MANO parameters (mano_core.read_params_file): one hand (betas
                 (10,), hand_pose (T, 45), global_orient (T, 3), transl (T, 3), side, default
                 right) or two (the keys prefixed right_ and left_); they become Blender
                 frames 1..T (in the files: frame k at time (k - 1) / fps, the first at 0).
                 Each hand performs its own motion; a hand the file lacks performs the
                 mirror image of the other's.
--profile NAME   the convention of --poses (a dataset's or library's: see docs/conventions.md;
                 read with mano_core.read_params).
--max-frames N   refuse --poses files of more than N frames (default 10000, ~2 min of export).
--fps N          frame rate of the motion (default 24).
--bake-shape     write the shaped hand (betas) as the rest mesh and skeleton in every format,
--no-bake-shape  or in none; default: the presets' (FBX yes, glTF no).
--formats LIST   comma-separated glb, fbx, blend (default glb,fbx).
--out DIR        output folder (default out), created if missing.

Outputs ``DIR/hand_right.glb``, ``DIR/hand_left.glb`` (add-on preset GLTF_WEB),
``DIR/hand_right.fbx``, ``DIR/hand_left.fbx`` (preset FBX_UNITY) and, with ``blend``,
``DIR/hands.blend`` holding the hands built. Models with more than 4 skin influences per vertex
(official MANO) get all influences in glTF (JOINTS_1...), for fidelity. Every
input is checked before anything is created; bad input exits with status 2 and a message.
Files are written to a temporary name in ``DIR`` and renamed, so an existing file survives a
failure. Status 1 means an export failed.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

_T0 = time.perf_counter()
REPO = Path(__file__).resolve().parents[1]
IN_BLENDER = "bpy" in sys.modules  # Blender preloads bpy; `python script.py` does not
MIN_BLENDER = (4, 2, 0)
FORMATS = ("glb", "fbx", "blend")
MAX_FRAMES = 10_000  # both hands to glb+fbx take ~12 ms a frame: ~2 min (100,000: over 13 min)
DEFAULT_FPS = 24.0

log = logging.getLogger("make_hands")


class InputError(Exception):
    """Bad command-line input; the message says what to fix."""


@dataclass(frozen=True)
class Plan:
    """Validated inputs: what to build and where to write it.

    motions : ``{side: mano_core.HandParams}`` for every side built, with ``--betas`` applied,
    or None without ``--poses``; betas : (10,) float, the shape of hands without a motion.
    """

    model_path: str  # '' for the bundled hand
    sides: tuple[str, ...]
    betas: object
    motions: dict | None
    formats: tuple[str, ...]
    out_dir: Path
    dense_weights: bool = False  # more than 4 skin influences per vertex
    fps: float = DEFAULT_FPS
    bake_shape: bool | None = None  # None: each preset's default


def _script_argv(argv: list[str]) -> list[str]:
    """The script's own arguments: after ``--`` inside Blender, else ``argv[1:]``."""
    if IN_BLENDER:
        return argv[argv.index("--") + 1:] if "--" in argv else []
    return argv[1:]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits with 2 too; keep one message style
        raise InputError(message)


def build_parser() -> argparse.ArgumentParser:
    from mano_core.naming import NUM_BETAS

    p = _Parser(prog="make_hands.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="", metavar="PATH",
                   help="MANO model file (.pkl or .npz); default: the bundled hand")
    p.add_argument("--hands", default="both", choices=("right", "left", "both"))
    p.add_argument("--betas", nargs="+", default=None, metavar="B",
                   help=f"{NUM_BETAS} shape coefficients")
    p.add_argument("--poses", default=None, metavar="FILE.npz",
                   help="one hand's MANO parameters: betas, hand_pose, global_orient, transl")
    p.add_argument("--profile", default=None, metavar="NAME",
                   help="convention of --poses (e.g. arctic, ho3d; default: this project's)")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS,
                   help=f"frame rate of the motion (default {DEFAULT_FPS:g})")
    p.add_argument("--bake-shape", action=argparse.BooleanOptionalAction, default=None,
                   help="write the shaped hand as the rest pose (default: FBX yes, glTF no)")
    p.add_argument("--formats", default="glb,fbx", help="comma-separated: glb, fbx, blend")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder")
    p.add_argument("--max-frames", type=int, default=MAX_FRAMES, metavar="N",
                   help=f"refuse poses files of more than N frames (default {MAX_FRAMES})")
    return p


def _finite_array(name: str, value, shape: tuple) -> "np.ndarray":
    from mano_core.validate import float_array

    try:
        return float_array(name, value, shape)
    except ValueError as e:
        raise InputError(str(e)) from None


def _parse_betas(values: list[str]):
    import numpy as np

    from mano_core.naming import NUM_BETAS

    if len(values) != NUM_BETAS:
        raise InputError(f"--betas: expected {NUM_BETAS} numbers, got {len(values)}")
    try:
        b = np.array([float(v) for v in values])
    except ValueError as e:
        raise InputError(f"--betas: {e}") from None
    return _finite_array("--betas", b, (NUM_BETAS,))


def load_poses(path: str, max_frames: int = MAX_FRAMES, profile: str | None = None,
               model=None) -> dict:
    """Read and check a poses file with the bounded readers of mano_core (this project's
    parameter file, or a dataset's or library's with ``profile``: ``mano_core.read_params``):
    ``{side: HandParams}`` as the file holds them, 1..max_frames frames, betas (10,) or
    (T, 10)."""
    import mano_core as mc
    from mano_core.naming import NUM_BETAS
    from mano_core.params import MAX_FRAMES as FILE_MAX_FRAMES

    if not Path(path).exists():
        raise InputError(f"--poses: no such file: {path}")
    try:  # the byte budget bounds the file; the frame limit is checked below with its name
        hands = (mc.read_params(path, profile, model=model) if profile else
                 mc.read_params_file(path, max_frames=max(max_frames, FILE_MAX_FRAMES)))
    except (OSError, ValueError, ImportError) as e:  # ModelFormatError names the problem
        raise InputError(f"--poses: {e}" if str(e).startswith(str(path)) else
                         f"--poses: {path}: {e}") from None
    for side, h in hands.items():
        log.info("--poses: %s hand, %d frames%s", side, h.num_frames,
                 f" ({profile} profile)" if profile else "")
        if h.num_frames > max_frames:
            raise InputError(f"--poses: {path} holds {h.num_frames} frames, more than the limit "
                             f"of {max_frames} (raise it with --max-frames)")
        if h.betas.shape[-1] != NUM_BETAS:
            raise InputError(f"--poses {side} betas: expected {NUM_BETAS} per frame, got shape "
                             f"{h.betas.shape}")
    return hands


def plan_motions(hands: dict, sides, betas=None) -> dict:
    """The motion of every side to build: the file's hand of that side, else the mirror image
    of the other (``HandParams.mirrored``); ``betas`` (10,) replace the file's, and betas that
    vary per frame become their mean (a rig has one shape)."""
    from mano_core.naming import other_side

    out = {}
    for side in sides:
        p = hands[side] if side in hands else hands[other_side(side)].mirrored()
        if betas is not None:
            p = p.replace(betas=betas)
        elif p.betas.ndim == 2:
            log.info("--poses: %s betas vary per frame; using their mean", side)
            p = p.replace(betas=p.betas.mean(0))
        out[side] = p
    return out


def validate(args: argparse.Namespace) -> Plan:
    """Check every input without touching Blender or the output folder."""
    import numpy as np

    import mano_core as mc
    from mano_core.fileio import check_output_dir
    from mano_core.naming import MAX_ABS_BETA as MAX_BETA, NUM_BETAS

    formats = tuple(dict.fromkeys(f.strip().lower() for f in args.formats.split(",") if f.strip()))
    bad = [f for f in formats if f not in FORMATS]
    if not formats or bad:
        raise InputError(f"--formats: expected a comma-separated subset of {','.join(FORMATS)}, "
                         f"got {args.formats!r}")
    if args.max_frames < 1:
        raise InputError(f"--max-frames: must be at least 1, got {args.max_frames}")
    if args.model:
        if not Path(args.model).is_file():
            raise InputError(f"--model: no such file: {args.model}")
        try:
            model = mc.load(args.model)
        except (ValueError, OSError) as e:  # ModelFormatError names the file and the problem
            raise InputError(f"--model: {e}") from None
    else:
        model = mc.default_model("right")
    if model.num_betas != NUM_BETAS:
        raise InputError(f"--model: has {model.num_betas} shape components, need {NUM_BETAS}")
    sides = ("right", "left") if args.hands == "both" else (args.hands,)
    betas = None if args.betas is None else _parse_betas(args.betas)
    motions = None
    if args.poses:
        hands = load_poses(args.poses, args.max_frames, args.profile, model)
        if betas is not None:
            log.info("--betas replace the betas of the poses file")
        motions = plan_motions(hands, sides, betas)
    if betas is None:
        betas = np.zeros(NUM_BETAS)
    for what, b in [("betas", betas)] + [(f"--poses {s} betas", m.betas)
                                         for s, m in (motions or {}).items()]:
        if np.abs(b).max() > MAX_BETA:
            raise InputError(f"{what}: each must lie in [-{MAX_BETA:g}, {MAX_BETA:g}] "
                             f"(Blender's shape-key slider limit), got {np.abs(b).max():g}")
    try:
        out = check_output_dir(args.out)
    except OSError as e:  # a file on the way, or not writable
        raise InputError(f"--out: {e}") from None
    if not (np.isfinite(args.fps) and 1.0 <= args.fps <= 1000.0):
        raise InputError(f"--fps: expected a frame rate in 1..1000, got {args.fps:g}")
    dense = bool(np.max(np.count_nonzero(model.weights, axis=1)) > 4)
    return Plan(str(Path(args.model).resolve()) if args.model else "", sides, betas, motions,
                formats, out, dense, float(args.fps), args.bake_shape)


def output_paths(plan: Plan) -> dict[tuple[str, str], Path]:
    """``{(side, format): path}``; the .blend file is keyed ``('both', 'blend')``."""
    paths = {}
    for fmt in plan.formats:
        if fmt == "blend":
            paths[("both", fmt)] = plan.out_dir / "hands.blend"
        else:
            for side in plan.sides:
                paths[(side, fmt)] = plan.out_dir / f"hand_{side}.{fmt}"
    return paths


# ---------------------------------------------------------------------- Blender part
def _check_blender() -> None:
    import bpy

    if tuple(bpy.app.version) < MIN_BLENDER:
        raise InputError(f"Blender {bpy.app.version_string} is too old: the MANO add-on needs "
                         f"Blender {'.'.join(map(str, MIN_BLENDER))} or newer")


def _enable_addon():
    """The add-on package and whether this script registered it: an enabled installed copy,
    else the source tree's, registered here (and unregistered by :func:`main`)."""
    import importlib

    for name, mod in list(sys.modules.items()):
        if name.startswith("bl_ext.") and name.endswith(".mano_hands") and hasattr(mod, "export"):
            return mod, False
    addon = importlib.import_module("blender_addon")
    addon.register()
    return addon, True


def _set_fps(scene, fps: float) -> None:
    """Scene frame rate ``fps`` as Blender stores it: an integer ``fps`` over ``fps_base``."""
    whole = max(1, round(fps))
    scene.render.fps, scene.render.fps_base = whole, whole / fps


def _clear_scene() -> None:
    import bpy

    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.actions,
                 bpy.data.cameras, bpy.data.lights, bpy.data.materials):
        for idb in list(coll):
            coll.remove(idb)


def _save_blend(path: Path) -> None:
    """Save the scene as ``path`` through a temporary file in the same folder."""
    import bpy

    from mano_core.fileio import atomic_target

    with atomic_target(path) as tmp:  # a fresh name: Blender writes no .blend1 backup
        res = bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, check_existing=False)
        if "FINISHED" not in res:
            raise RuntimeError(f"saving {path.name} failed ({res})")


def run(plan: Plan, addon) -> int:
    import bpy

    log.info("Blender %s, add-on %s (%.2f s)", bpy.app.version_string, addon.__name__,
             time.perf_counter() - _T0)
    _clear_scene()
    _set_fps(bpy.context.scene, plan.fps)
    hands = {}
    for side in plan.sides:
        t = time.perf_counter()
        model, notes = addon.models.hand_model(side, plan.model_path)
        for note in notes:
            log.info("%s", note)
        motion = None if plan.motions is None else plan.motions[side]
        if motion is not None:
            model = motion.model_for(model)  # a subject's own template, when the file has one
        (arm,) = addon.builder.build_hands(bpy.context, [model])
        addon.hand.set_betas(arm, plan.betas if motion is None else motion.betas)
        if motion is not None:
            addon.keyframes.keyframe_motion(arm, motion.hand_pose, motion.global_orient,
                                            motion.transl, frame_start=1, frames=motion.frames)
        hands[side] = arm
        log.info("built %s (%.2f s)%s", arm.name, time.perf_counter() - t,
                 f", keyed {motion.num_frames} frames" if motion is not None else "")
    all_influences = plan.dense_weights
    if all_influences and "glb" in plan.formats:
        log.info("model has more than 4 influences per vertex: glTF gets all of them "
                 "(JOINTS_1...); engines reading 4 need a pruned model")
    plan.out_dir.mkdir(parents=True, exist_ok=True)
    for (side, fmt), path in output_paths(plan).items():
        t = time.perf_counter()
        if fmt == "blend":
            _save_blend(path)
        elif fmt == "glb":
            addon.export.export_hand(hands[side], path, "GLTF_WEB", all_influences=all_influences,
                                     bake_shape=plan.bake_shape)
        else:
            addon.export.export_hand(hands[side], path, "FBX_UNITY", bake_shape=plan.bake_shape)
        log.info("wrote %s (%d bytes, %.2f s)", path, path.stat().st_size,
                 time.perf_counter() - t)
    log.info("done in %.2f s since the script started", time.perf_counter() - _T0)
    return 0


def main(argv: list[str] | None = None) -> int:
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("make_hands: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
        log.propagate = False
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    try:
        if IN_BLENDER:
            _check_blender()
        args = build_parser().parse_args(_script_argv(sys.argv if argv is None else argv))
        plan = validate(args)
    except (InputError, ValueError, OSError) as e:
        log.error("error: %s", " ".join(str(e).split()))
        return 2
    log.info("model %s, hands %s, betas %s, %s, formats %s -> %s",
             plan.model_path or "bundled", "+".join(plan.sides),
             "zeros" if not plan.betas.any() else "given",
             f"motion at {plan.fps:g} fps" if plan.motions else "rest pose",
             ",".join(plan.formats), plan.out_dir)
    addon, registered = _enable_addon()
    try:
        return run(plan, addon)
    except Exception as e:  # noqa: BLE001 - report any export failure as one clear line
        log.error("export failed: %s: %s", type(e).__name__, e)
        return 1
    finally:
        if registered:
            addon.unregister()


if __name__ == "__main__":
    _status = main()  # puts the repository on sys.path
    from blender_addon.process import exit_process  # bpy wheels can crash at teardown

    exit_process(_status)
