"""Fixtures of the core tier."""

import numpy as np
import pytest

from synth import make_model


@pytest.fixture
def model():
    return make_model(0)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
