"""``ccil results probes``: what each probed representation holds, from the stored ``probes`` rows, and their figure."""

from __future__ import annotations

from pathlib import Path

from flows.cli import UsageError


def print_stored_probes(root: Path, env: str | None) -> int:
    """One line per probed representation (newest file per key), and one figure per game comparing them."""
    from causalcore.data.paths import safe_name
    from causalcore.data.tables import read_table
    from causalcore.plots.figures import save_figure
    from causalcore.plots.probes import probe_figure
    from causalcore.representation.probes import probe_summary, summary_text

    df = read_table("probes", root / "probes", env=env, latest=("env", "representation", "resolution", "setting", "seed"))
    if df.empty:
        raise UsageError(f"no probe rows under {root}; run `ccil intervene --env pong` (it probes the VAE) first")
    if df.attrs["stale_files"]:
        print(f"(left out: {df.attrs['stale_files']} files of earlier probes of the same representations)")
    for name, part in df.groupby("env"):
        print(f"\n{name}:")
        for line in probe_summary(part).to_dict(orient="records"):
            print(f"- {summary_text(line)}")
        path = save_figure(probe_figure(part, title=name), root / "figures" / f"probes_{safe_name(name)}_compared.png")
        print(f"figure: {path}")
    return 0
