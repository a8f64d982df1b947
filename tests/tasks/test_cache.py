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
    source = b"import os\nfrom causalcore.data import experts\n\ndef f():\n    from causalcore.representation.vae_serialize import load_vae\n    import causalcore.search.graphs\n"
    assert cache._imported_modules(source) == {
        "causalcore", "causalcore.data", "causalcore.data.experts", "causalcore.representation",
        "causalcore.representation.vae_serialize", "causalcore.search", "causalcore.search.graphs",
    }


def test_relative_imports_inside_the_library_are_resolved():
    source = b"from .graphs import to_bits\nfrom ..imitation import losses\nfrom . import linear_model\n"
    assert cache._imported_modules(source, "causalcore.search") == {
        "causalcore", "causalcore.search", "causalcore.search.graphs", "causalcore.imitation",
        "causalcore.imitation.losses", "causalcore.search.linear_model",
    }


def test_a_relative_import_in_the_library_reaches_the_digest(edited, monkeypatch, tmp_path):
    # A library module that imports a sibling relatively: an edit of the sibling changes the key.
    graphs = "causalcore.search.graphs"
    monkeypatch.setitem(cache.SNAPSHOT, graphs, cache.SNAPSHOT[graphs] + b"\nfrom .linear_model import fit_linear\n")
    task = tmp_path / "probe.py"
    task.write_text("from causalcore.search.graphs import to_bits\n")
    before = cache.library_digest(str(task))
    edited("causalcore.search.linear_model")
    assert cache.library_digest(str(task)) != before


def test_an_edit_recomputes_the_tasks_that_reach_it_and_only_those(edited):
    mdp, vae, bc = (str(ROOT / "tasks" / f"{name}.py") for name in ("mdp", "vae", "bc"))
    before = {path: cache.library_digest(path) for path in (mdp, vae, bc)}
    edited("causalcore.representation.vae")
    assert cache.library_digest(vae) != before[vae]  # imports causalcore.representation.vae itself
    assert cache.library_digest(mdp) == before[mdp]  # the confusing MDP never reaches the VAE
    assert cache.library_digest(bc) == before[bc]


def test_a_transitive_import_counts(edited):
    # tasks/bc.py imports causalcore.studies.diagnosis, which reaches causalcore.envs.rollout: an edit there reaches BC.
    bc = str(ROOT / "tasks" / "bc.py")
    assert "causalcore.envs.rollout" not in cache._imported_modules((ROOT / "tasks" / "bc.py").read_bytes())
    before = cache.library_digest(bc)
    edited("causalcore.envs.rollout")
    assert cache.library_digest(bc) != before
