"""Fixtures of the dataset tier (runs under .venv: the bpy wheel and the ``dataset`` extra).

One local Ray session (2 CPUs) is shared by every test that needs Ray: starting Ray takes
seconds. ``bpy`` is imported only by the render tests, with a private user folder.
"""

from __future__ import annotations

import os
import tempfile

import pytest



@pytest.fixture(scope="session")
def ray_session():
    import ray

    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR",
                 log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session")
def bpy_module():
    """``bpy`` with a temporary user folder (unless an earlier tier already chose one)."""
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="mano_ds_user_"))
    import bpy

    return bpy
