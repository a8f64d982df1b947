"""``ccil results probes``: stored probe rows of two representations, printed side by side, and their figure."""

import re

import numpy as np

from causalcore.data.tables import write_rows
from causalcore.representation.probes import probe_rows
from flows.cli import main


def _rows(representation, holds_position, seed=0):
    rng = np.random.default_rng(seed)
    n, episode = 400, np.repeat(np.arange(4), 100)
    x, prev = rng.normal(size=n), rng.integers(0, 3, n)
    latents = np.c_[x * holds_position + 0.1 * rng.normal(size=n), prev + 0.1 * rng.normal(size=n), rng.normal(size=(n, 3))]
    return probe_rows(latents, {"ball_x": (x, np.ones(n, bool))}, prev, episode, env="pong", representation=representation,
                      resolution="32x32", setting="confounded", seed=seed)  # fmt: skip


def test_stored_probes_are_printed_per_representation_with_a_figure(capsys, tmp_path):
    folder = tmp_path / "probes" / "pong"
    write_rows("probes", _rows("vae(latents=5)", True), folder / "a.parquet")
    write_rows("probes", _rows("blind", False), folder / "b.parquet")
    assert main(["results", "probes", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    lines = {line.split(" on ")[0]: line for line in out.splitlines() if line.startswith("- ")}
    r2 = {name: float(re.search(r"ball_x (-?[0-9.]+)", line).group(1)) for name, line in lines.items()}
    assert r2["- vae(latents=5)"] > 0.95 and abs(r2["- blind"]) < 0.05, r2
    assert "over 5 latents" in lines["- blind"]
    assert (tmp_path / "figures" / "probes_pong_compared.png").stat().st_size > 0


def test_no_probes_is_a_one_line_error(capsys, tmp_path):
    (tmp_path / "probes").mkdir()
    assert main(["results", "probes", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no probe rows" in err
