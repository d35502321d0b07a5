import numpy as np
import pytest

import zerog


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


from helpers import random_q  # noqa: E402,F401  (kept importable from conftest)


CATALOGUE_ARMS = sorted(zerog.CATALOGUE)
