"""Fixtures of the scan tier (needs the 'scan' extra: libigl, scipy, trimesh, plyfile)."""

import pytest

import mano_core as mc


@pytest.fixture(scope="session")
def model():
    return mc.default_model("right")
