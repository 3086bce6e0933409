"""Tests that need an environment ``make test`` builds (the other-numpy venv, the console
script, three.js under node): outside ``make test`` they skip with the reason; under it
(``MANO_HANDS_FULL_TEST=1``) a missing environment is a failure, never a silent skip."""

from __future__ import annotations

import os

import pytest

FULL_TEST = os.environ.get("MANO_HANDS_FULL_TEST") == "1"


def require(available: bool, reason: str) -> None:
    """Skip the calling test with ``reason`` unless ``available``; fail instead under make test."""
    if available:
        return
    if FULL_TEST:
        pytest.fail(f"{reason}; `make test` builds it, so it must be there")
    pytest.skip(reason)
