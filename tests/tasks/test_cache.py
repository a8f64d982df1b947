"""The library part of the cache key: a task's key follows the causalcore code it reaches, nothing else."""

import pytest

from tasks import cache

ROOT = cache.LIBRARY.parent


@pytest.fixture
def edited(monkeypatch):
    """Edit one library module in the snapshot (as if its file had changed), digests recomputed."""

    def edit(module: str) -> None:
        monkeypatch.setitem(cache.SNAPSHOT, module, cache.SNAPSHOT[module] + b"\n# edited\n")
        cache.library_digest.cache_clear()

    cache.library_digest.cache_clear()
    yield edit
    cache.library_digest.cache_clear()


def test_imports_anywhere_in_a_module_are_found():
    source = b"import os\nfrom causalcore import experts\n\ndef f():\n    from causalcore.vae import load_vae\n    import causalcore.graphs\n"
    assert cache._imported_modules(source) == {"causalcore", "causalcore.experts", "causalcore.vae", "causalcore.graphs"}


def test_an_edit_recomputes_the_tasks_that_reach_it_and_only_those(edited):
    mdp, vae, bc = (str(ROOT / "tasks" / f"{name}.py") for name in ("mdp", "vae", "bc"))
    before = {path: cache.library_digest(path) for path in (mdp, vae, bc)}
    edited("causalcore.vae")
    assert cache.library_digest(vae) != before[vae]  # imports causalcore.vae itself
    assert cache.library_digest(mdp) == before[mdp]  # the confusing MDP never reaches the VAE
    assert cache.library_digest(bc) == before[bc]


def test_a_transitive_import_counts(edited):
    # tasks/bc.py imports causalcore.diagnosis, which imports causalcore.rollout: an edit there reaches BC.
    bc = str(ROOT / "tasks" / "bc.py")
    assert "causalcore.rollout" not in cache._imported_modules((ROOT / "tasks" / "bc.py").read_bytes())
    before = cache.library_digest(bc)
    edited("causalcore.rollout")
    assert cache.library_digest(bc) != before
