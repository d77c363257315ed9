import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("COUPLING_EXPLORER_CACHE", str(ROOT / ".ci-cache"))

from derivations.derive import derive  # noqa: E402
from derivations.models import MODELS, get_model  # noqa: E402

ALL_MODELS = list(MODELS)


@pytest.fixture(scope="session")
def derivations_by_name():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = derive(get_model(name))
        return cache[name]

    return get
