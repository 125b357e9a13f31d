import os

import pytest

os.environ.setdefault("BINPICK_CACHE", os.path.join(os.path.dirname(__file__), "..", ".cache", "binpick"))


@pytest.fixture(scope="session")
def default_config():
    from binpick.config import load_config

    return load_config()
