import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("default", deadline=None, max_examples=60)
settings.register_profile("slow", deadline=None, max_examples=1000)
settings.load_profile("default")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
