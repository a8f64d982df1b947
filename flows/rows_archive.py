"""The row tables of a results root, kept in a small committed folder (``results-rows/``) and put back from it.

``results/`` is not tracked: a machine that comes back bare loses every row, and RESULTS.md cannot be
regenerated without rerunning the studies. The archive holds only the Parquet row tables that the
results document and ``ccil results`` read (``ROW_TABLES``), at their paths relative to the root; never
demonstrations, models, pools, latents, figures or the Prefect cache (``.prefect/``).

Readers keep the newest file of each key by its modification time (``causalcore.data.tables.read_table``)
and git does not keep modification times, so ``MANIFEST`` records each file's time (and its SHA-256 and
size); a restore sets the time back and checks the digest.

A restored row never stands in for a cached task whose models or pools are gone: a bare root has no
``.prefect/`` records, so a rerun computes every task again and rewrites its rows; where records remain,
a hit also checks the model each task writes beside its row (``tasks.cache.WRITTEN_BESIDE``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from causalcore.data.atomic import atomic_path, write_text_atomic
from causalcore.data.tables import ResultsError, read_parquet

# The folders of row tables that RESULTS.md's readers open (flows/results_document.py, flows/results_recorded.py,
# causalcore/studies/stored.py and comparison.py), relative to the results root; patterns where a study names its own
# (``references_folder``: the levels of a study on the first samples of longer draws).
ROW_TABLES = (
    "confusing_mdp", "diagnosis", "references", "latent_references", "references_pool[0-9]*", "latent_references_pool[0-9]*",
    "interventions", "refits", "discovery", "mutual_information", "probes", "reliance",
    "recorded/diagnosis", "recorded/interventions", "recorded/refits",
)
MANIFEST = "MANIFEST.json"
ARCHIVE = "results-rows"  # the committed folder, beside results/ in the checkout


@dataclass
class Copied:
    """What an archive or a restore did, by relative path."""

    copied: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)  # archive: already archived as they are
    skipped: list[str] = field(default_factory=list)  # restore: already present in the root, left as they are
    removed: list[str] = field(default_factory=list)  # archive: archived before, gone from the root since
    bytes: int = 0  # the archive's row files in all (archive), or the bytes copied (restore)


def row_files(root: Path) -> list[str]:
    """The row tables under ``root``, as sorted paths relative to it (temporaries of atomic writes, dot-files, left out)."""
    found = []
    for folder in sorted({folder for table in ROW_TABLES for folder in root.glob(table)}):
        if folder.is_dir():
            found += [p.relative_to(root).as_posix() for p in folder.rglob("*.parquet")
                      if p.is_file() and not any(part.startswith(".") for part in p.relative_to(root).parts)]
    return sorted(found)


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_manifest(archive: Path) -> dict[str, dict]:
    path = archive / MANIFEST
    if not path.is_file():
        return {}
    try:
        entries = json.loads(path.read_text())["files"]
    except (ValueError, KeyError, TypeError):
        raise ResultsError(f"{path} is not a rows manifest; delete it and run `ccil results archive` again") from None
    return entries


def copy_with_time(source: Path, target: Path, mtime_ns: int) -> None:
    """``source`` to ``target`` atomically, with the modification time the readers order runs by."""
    with atomic_path(target, suffix=".parquet") as tmp:
        shutil.copyfile(source, tmp)
        os.utime(tmp, ns=(mtime_ns, mtime_ns))


def archive_rows(root: str | Path, archive: str | Path) -> Copied:
    """Make ``archive`` hold the row tables of ``root`` as they are now (and only those) and its manifest.

    Every file is checked to be whole Parquet before anything is written. Files archived before and gone
    from the root since are removed (only files the manifest lists are ever touched).
    """
    root, archive = Path(root), Path(archive)
    if not root.is_dir():
        raise ResultsError(f"results root {root} does not exist; pass --out the folder that holds the row tables")
    if archive.resolve() == root.resolve() or root.resolve().is_relative_to(archive.resolve()):
        raise ResultsError(f"--to {archive} holds the results root {root}; archive to a folder of its own, e.g. --to {ARCHIVE}")
    names = row_files(root)
    if not names:
        raise ResultsError(f"no row tables under {root} (looked in {', '.join(ROW_TABLES)}); run a study first")
    for name in names:
        read_parquet(root / name)  # a truncated file stops the archive here, named (ResultsError)
    old = read_manifest(archive)
    done, entries = Copied(), {}
    for name in names:
        source = root / name
        stat = source.stat()
        entry = {"sha256": sha256(source), "bytes": stat.st_size, "mtime_ns": stat.st_mtime_ns}
        target = archive / name
        if old.get(name) == entry and target.is_file() and sha256(target) == entry["sha256"]:
            done.unchanged.append(name)
        else:
            copy_with_time(source, target, stat.st_mtime_ns)
            done.copied.append(name)
        entries[name] = entry
        done.bytes += stat.st_size
    for name in sorted(set(old) - set(entries)):
        (archive / name).unlink(missing_ok=True)
        done.removed.append(name)
    write_text_atomic(json.dumps({"tables": list(ROW_TABLES), "files": entries}, indent=1, sort_keys=True) + "\n", archive / MANIFEST)
    return done


def restore_rows(archive: str | Path, root: str | Path) -> Copied:
    """Copy ``archive``'s row files into ``root`` with their recorded times; a file already in ``root`` is left as it is.

    The archive is checked against its manifest (every file listed, present, with its digest) before anything is copied.
    """
    archive, root = Path(archive), Path(root)
    if not archive.is_dir():
        raise ResultsError(f"rows archive {archive} does not exist; pass --from the folder `ccil results archive` wrote ({ARCHIVE}/)")
    entries = read_manifest(archive)
    if not entries:
        raise ResultsError(f"{archive} has no {MANIFEST}; it is not a rows archive (`ccil results archive --to {archive}` writes one)")
    unlisted = sorted(set(row_files(archive)) - set(entries))
    if unlisted:
        raise ResultsError(f"{archive}: {unlisted[0]} is not in {MANIFEST} ({len(unlisted)} such files); run `ccil results archive` again")
    for name, entry in sorted(entries.items()):
        if not (archive / name).is_file() or sha256(archive / name) != entry["sha256"]:
            raise ResultsError(f"{archive / name}: missing or not the file {MANIFEST} lists (SHA-256 differs); check out the archive again")
    done = Copied()
    for name, entry in sorted(entries.items()):
        target = root / name
        if target.exists():
            done.skipped.append(name)
            continue
        copy_with_time(archive / name, target, entry["mtime_ns"])
        done.copied.append(name)
        done.bytes += entry["bytes"]
    return done
