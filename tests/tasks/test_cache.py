"""The library part of the cache key: a task's key follows the causalcore code it reaches, nothing else."""

import re
import threading
import time
from pathlib import Path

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
    edited_source = cache.SNAPSHOT[graphs] + b"\nfrom .linear_model import fit_linear\n"
    monkeypatch.setitem(cache.SNAPSHOT, graphs, edited_source)
    monkeypatch.setitem(cache.IMPORTS, graphs, frozenset(cache._imported_modules(edited_source, "causalcore.search")))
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


# --- keys under threads: every concurrent task keyed, every one a hit on the rerun -------------

N_CONCURRENT = 48


class _Finalized:
    def __del__(self):
        sum(range(100))  # Python code run by whichever thread's allocation triggers the collection


@pytest.fixture
def garbage_with_finalizers():
    """Cyclic garbage with ``__del__``, made on a thread of its own, as a served sweep makes plenty of.

    The cyclic collector runs the finalizers in the middle of another thread's work, so
    that thread gives up the GIL there: inside ast.parse, concurrent calls failed (CPython 3.11).
    """
    stop = threading.Event()

    def churn():
        while not stop.is_set():
            cycle = [_Finalized() for _ in range(20)]
            for item in cycle:
                item.cycle = cycle
            time.sleep(0.001)

    thread = threading.Thread(target=churn, daemon=True)
    thread.start()
    yield
    stop.set()
    thread.join()


def _trajectory_files(root: Path) -> dict[Path, tuple[int, int]]:
    return {path: (path.stat().st_ino, path.stat().st_mtime_ns) for path in sorted(root.glob("seed*.parquet"))}


def test_keys_computed_on_many_threads_at_once_all_hit_on_the_rerun(prefect_harness, tmp_path, garbage_with_finalizers):
    # The first key of a task module walks its imports: many threads do so at once here (the
    # digests forgotten), as in a served sweep, where concurrent ast.parse calls failed on CPython 3.11.
    from prefect import flow
    from prefect.task_runners import ThreadPoolTaskRunner

    from tasks.mdp import confusing_mdp_trajectories

    mdp = dict(flip_prob=0.01)
    (trajectories,) = cache.under(tmp_path, confusing_mdp_trajectories)

    @flow(task_runner=ThreadPoolTaskRunner(max_workers=N_CONCURRENT))
    def many() -> list[str]:
        futures = [trajectories.submit(mdp, (0.5, 0.5), 20, seed, str(tmp_path / f"seed{seed}.parquet")) for seed in range(N_CONCURRENT)]
        for future in futures:
            future.wait()
        return [future.state.name for future in futures]

    cache.library_digest.cache_clear()
    assert many() == ["Completed"] * N_CONCURRENT
    written = _trajectory_files(tmp_path)
    assert len(written) == N_CONCURRENT
    cache.library_digest.cache_clear()
    assert many() == ["Cached"] * N_CONCURRENT, "a task was recomputed"
    assert _trajectory_files(tmp_path) == written, "a finished file was rewritten"


def test_readable_means_whole(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    import torch

    table, model = tmp_path / "rows.parquet", tmp_path / "model.pt"
    pq.write_table(pa.table({"x": [1.0, 2.0]}), table)
    torch.save({"w": torch.arange(1000.0)}, model)
    assert cache.readable(table) and cache.readable(model)
    for path in (table, model):
        path.write_bytes(path.read_bytes()[:-20])  # cut short, as by a kill or a full disk
        assert not cache.readable(path)
    assert not cache.readable(tmp_path / "absent.parquet") and not cache.readable(tmp_path)


# --- typed configs key as the dicts they replaced: the stored results stay valid ---------------

# Mountaincar's configs exactly as the flows handed them to the tasks when tasks took dicts (written out
# by hand: asdict of its BCConfig, and StudyBudget.to_dict() with its query counts as a list).
LEGACY_BC = {"hidden": 64, "n_layers": 4, "learning_rate": 1e-3, "weight_decay": 0.0, "batch_size": 64, "steps": 500, "graphs": "all-ones"}
LEGACY_BUDGET = {"episodes": 20, "query_counts": [5, 10, 20, 50, 100, 200, 500], "mix_episodes": 10, "dagger_queries": 5000, "dagger_rounds": 15}


def _task_key(task, inputs: dict, policy) -> str:
    from types import SimpleNamespace

    return policy.compute_key(SimpleNamespace(task=task), inputs, {})


def test_a_task_called_with_a_typed_config_keys_as_with_the_legacy_dict():
    from prefect.cache_policies import INPUTS, TASK_SOURCE

    from causalcore.studies.defaults import bc_config, study_defaults
    from tasks.bc import clone_and_score_task
    from tasks.interventions import intervention_rows

    stock = INPUTS + TASK_SOURCE + cache.LibrarySource()  # Prefect's own INPUTS, over the dicts
    common = dict(env="mountaincar", seed=0, n_demos=100, n_eval_episodes=5, start="standard", demonstrator="greedy")
    typed = {**common, "setting": "original", "train_path": "a.parquet", "test_path": "b.parquet", "bc": bc_config("mountaincar"),
             "expert_reward": -100.0, "row_path": "r.parquet"}
    legacy = {**typed, "bc": LEGACY_BC}
    assert _task_key(clone_and_score_task, typed, clone_and_score_task.cache_policy.policy) == _task_key(clone_and_score_task, legacy, stock)

    typed = {**common, "method": "dropout", "prior": "uniform", "policy": {"model_path": "m.pt"}, "train_path": "a.parquet",
             "experts_dir": "experts", "expert_sha": "abc", "budget": study_defaults("mountaincar")["budget"], "bc": bc_config("mountaincar"),
             "row_path": "r.parquet", "vae": None}
    legacy = {**typed, "budget": LEGACY_BUDGET, "bc": LEGACY_BC}
    assert _task_key(intervention_rows, typed, intervention_rows.cache_policy.policy) == _task_key(intervention_rows, legacy, stock)
    # The VAE's config as the flow passed it before its view and decoder options existed: the eight
    # fields of that VAEConfig, written out, its channels a list.
    from causalcore.representation.vae_training import VAEConfig
    from tasks.vae import fit_vae

    vae = VAEConfig(latent_dim=30, steps=5000)
    typed_vae = {"env": "pong", "setting": "confounded", "frames_path": "f.parquet", "n_frames": 20000, "config": vae, "model_path": "v.pt"}
    legacy_vae = {**typed_vae, "config": dict(latent_dim=30, beta=1.0, steps=5000, batch_size=128, lr=1e-3, seed=0, channels=[32, 64, 64], hidden=256)}
    assert _task_key(fit_vae, typed_vae, fit_vae.cache_policy.policy) == _task_key(fit_vae, legacy_vae, stock)
    # The key still sees the config: another value, another key.
    changed = {**typed, "bc": bc_config("mountaincar", {"steps": 501})}
    assert _task_key(intervention_rows, changed, intervention_rows.cache_policy.policy) != _task_key(intervention_rows, legacy, stock)
    # Early stopping keys where it is set, and only there.
    stopping = {**typed, "bc": bc_config("mountaincar", {"validation": 0.1})}
    assert _task_key(intervention_rows, stopping, intervention_rows.cache_policy.policy) != _task_key(intervention_rows, legacy, stock)


def test_result_file_names_hash_a_typed_config_as_the_legacy_dict():
    import hashlib
    import json

    from causalcore.studies.defaults import bc_config, study_defaults

    expected = hashlib.sha256(json.dumps([LEGACY_BC, LEGACY_BUDGET, 20, "standard", "abc"], sort_keys=True).encode()).hexdigest()[:10]
    assert cache.short_hash(bc_config("mountaincar"), study_defaults("mountaincar")["budget"], 20, "standard", "abc") == expected


# --- a hit stands for every file the task wrote, the model beside its row included -------------


def _outputs_key(task_name: str, row_path: Path) -> str:
    from types import SimpleNamespace

    from prefect.cache_policies import CachePolicy

    class Fixed(CachePolicy):
        def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs):
            return "key"

    recorded = SimpleNamespace(exists=lambda key: True)  # the cache holds a record under "key"
    policy = cache.OutputsOnDisk(policy=Fixed(), outputs=("row_path",))
    return policy.compute_key(SimpleNamespace(task=SimpleNamespace(name=task_name), result_store=recorded), {"row_path": str(row_path)}, {})


def test_a_row_without_the_model_written_beside_it_is_not_a_hit(tmp_path):
    """A row put back alone (``ccil results restore``) beside a surviving cache record: the task runs again."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import torch

    row = tmp_path / "original-n40-seed0-t.parquet"
    pq.write_table(pa.table({"x": [1.0]}), row)
    assert _outputs_key("clone-and-score", row).startswith("key-rebuild-")  # its imitator is gone
    assert _outputs_key("intervene", row) == "key"  # a task that writes its row alone
    torch.save({"w": torch.ones(3)}, row.with_suffix(".pt"))
    assert _outputs_key("clone-and-score", row) == "key"


def test_every_task_that_saves_a_model_beside_its_row_says_so():
    """``WRITTEN_BESIDE`` names each task whose code writes ``row_path.with_suffix(".pt")`` or the like."""
    import importlib
    import inspect
    import pkgutil

    from prefect import Task

    import tasks

    found = {}
    for info in pkgutil.iter_modules(tasks.__path__):
        module = importlib.import_module(f"tasks.{info.name}")
        for obj in vars(module).values():
            if isinstance(obj, Task) and obj.__module__ == module.__name__:
                source = inspect.getsource(obj.fn)
                suffixes = tuple(sorted(set(re.findall(r'with_suffix\("(\.\w+)"\)', source))))
                if suffixes:
                    found[obj.name] = suffixes
    assert found == cache.WRITTEN_BESIDE
