"""This project's own parameter files (``mano_core.params``): read as they are."""

from __future__ import annotations

from ..params import read_params_file

SUMMARY = "this project's .npz: betas, hand_pose (T, 45) flat-mean axis-angle, global_orient, transl"
USES = ()
OPTIONS: dict = {}


def read(path, ctx):
    return read_params_file(path)
