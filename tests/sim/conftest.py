import pytest


@pytest.fixture(scope="session")
def peg_small(tmp_path_factory):
    from sim.arm import peg_in_hole

    cache = tmp_path_factory.mktemp("peg_cache")
    recs = peg_in_hole(n_users=3, n_trials=2, random_state=3, progress=False, cache_dir=cache)
    return recs, cache


@pytest.fixture(scope="session")
def paint_small():
    from sim.arm import painting

    return painting(n_users=1, n_trials=1, random_state=4, progress=False)
