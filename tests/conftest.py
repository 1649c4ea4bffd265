import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    """Generated files go to a temporary cache, never the user's ~/.cache/drake_grasp."""
    mp = pytest.MonkeyPatch()
    mp.setenv("DRAKE_GRASP_CACHE", str(tmp_path_factory.mktemp("drake_grasp_cache")))
    yield
    mp.undo()
