"""The confusing MDP of thesis chapter 2 (Fig 2.5, 2.6) as a Prefect flow.

grid of imitators (exact stationary values) -> confusing_mdp/grid.parquet ->
Fig 2.6; one sampled trajectory per policy -> Fig 2.5; both figures are drawn
from the Parquet files read back, then a summary table and a report artifact.
"""

from __future__ import annotations

from pathlib import Path

from prefect import flow
from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)

from causalcore.data.tables import read_parquet, read_table
from causalcore.envs.confusing_mdp import (
    CONFUSED_DEMO_MIN,
    CONFUSED_ROLLOUT_MAX,
    ConfusingMDP,
    causally_confused,
    check_grid,
)
from causalcore.plots.figures import save_figure
from causalcore.plots.mdp import fig_2_5, fig_2_6
from flows.shared import figure_markdown
from tasks.cache import short_hash, under
from tasks.mdp import confusing_mdp_grid, confusing_mdp_summary, confusing_mdp_trajectories

DEFAULT_MDP = ConfusingMDP()


@flow(name="confusing-mdp", flow_run_name="confusing-mdp-{resolution}x{resolution}", log_prints=True)
def confusing_mdp_flow(
    resolution: int = 101,
    half_range: float = 10.0,
    flip_prob: float = DEFAULT_MDP.flip_prob,
    reward_no_brake_person: float = DEFAULT_MDP.reward_no_brake_person,
    reward_brake_no_person: float = DEFAULT_MDP.reward_brake_no_person,
    imitator: tuple[float, float] = (-8.0, 10.0),
    trajectory_steps: int = 300,
    seed: int = 0,
    out: str = "results",
) -> dict:
    """Solve every imitator on a (alpha, beta) grid exactly; write the table, Fig 2.6, Fig 2.5 and artifacts."""
    mdp = dict(flip_prob=flip_prob, reward_no_brake_person=reward_no_brake_person, reward_brake_no_person=reward_brake_no_person)
    ConfusingMDP(**mdp)  # bad parameters fail here, in one line, before any task runs
    check_grid(resolution, half_range)
    if trajectory_steps <= 0:
        raise ValueError(f"a trajectory needs a positive number of steps, got {trajectory_steps}")
    root = Path(out)
    grid_task, trajectories_task, summary_task = under(root, confusing_mdp_grid, confusing_mdp_trajectories, confusing_mdp_summary)
    imitator = (float(imitator[0]), float(imitator[1]))

    progress = create_progress_artifact(0.0, key="confusing-mdp-progress", description="confusing MDP: steps done")

    # 1. Every imitator of eq. 2.2 on the grid, solved exactly: the confusing_mdp table.
    grid_path = grid_task(mdp, resolution, float(half_range), str(root / "confusing_mdp" / "grid.parquet"))
    update_progress_artifact(progress, 50.0)

    # 2. One sampled person path; the expert and the confused imitator react to it (Fig 2.5 data).
    key = short_hash(mdp, imitator, trajectory_steps, seed)
    trajectory_path = trajectories_task(
        mdp, imitator, trajectory_steps, seed, str(root / "confusing_mdp_trajectories" / f"fig_2_5-{key}.parquet")
    )

    # 3. The figures, from the Parquet files read back.
    grid = read_table("confusing_mdp", root / "confusing_mdp")
    trajectories = read_parquet(trajectory_path).to_pandas()
    figure_2_6 = save_figure(fig_2_6(grid), root / "figures" / "fig_2_6.png")
    figure_2_5 = save_figure(fig_2_5(trajectories), root / "figures" / "fig_2_5.png")
    update_progress_artifact(progress, 75.0)

    # 4. The exact metrics of the named imitators and the report.
    summary = summary_task(mdp)
    publish(summary, grid, figure_2_6, figure_2_5, resolution, half_range, mdp, root, seed)
    update_progress_artifact(progress, 100.0)
    return {
        "rows": len(grid),
        "grid": grid_path,
        "trajectories": trajectory_path,
        "figures": [str(figure_2_6), str(figure_2_5)],
        "summary": summary,
    }


def publish(summary: list[dict], grid, figure_2_6: Path, figure_2_5: Path, resolution: int, half_range: float, mdp: dict, root: Path, seed: int = 0) -> None:
    """The named imitators as a table artifact; the figures and the command as markdown."""
    worst = grid.loc[grid.reward.idxmin()]
    rows = [*summary, {"imitator": f"worst on the grid ({worst.alpha:g}, {worst.beta:g})",
                       "demo_accuracy": worst.demo_accuracy, "rollout_accuracy": worst.rollout_accuracy, "reward": worst.reward}]
    table = [
        {
            "imitator": r["imitator"],
            "demo accuracy": f"{100 * r['demo_accuracy']:.2f}%",
            "roll-out accuracy": f"{100 * r['rollout_accuracy']:.2f}%",
            "reward per step": f"{r['reward']:.3f}",
        }
        for r in rows
    ]
    create_table_artifact(table, key="confusing-mdp", description=f"Confusing MDP (flip probability {mdp['flip_prob']:g}): exact stationary metrics")
    share = 100.0 * causally_confused(grid.demo_accuracy, grid.rollout_accuracy).mean()
    command = f"ccil mdp --resolution {resolution} --range {half_range:g} --flip-prob {mdp['flip_prob']:g} --seed {seed} --out {root}"
    defaults = dict(reward_no_brake_person=DEFAULT_MDP.reward_no_brake_person, reward_brake_no_person=DEFAULT_MDP.reward_brake_no_person)
    if any(mdp[k] != v for k, v in defaults.items()):
        command = (f"python -c \"from flows.mdp import confusing_mdp_flow; confusing_mdp_flow(resolution={resolution}, "
                   f"half_range={half_range!r}, seed={seed}, out={str(root)!r}, **{mdp!r})\"")
    create_markdown_artifact(
        f"# Confusing MDP (thesis chapter 2)\n\n"
        f"{figure_markdown(figure_2_6, 'Fig 2.6')}{figure_markdown(figure_2_5, 'Fig 2.5')}"
        f"{len(grid)} imitators on [-{half_range:g}, {half_range:g}]^2; causally confused "
        f"(demonstration accuracy >= {100 * CONFUSED_DEMO_MIN:g}%, roll-out accuracy <= {100 * CONFUSED_ROLLOUT_MAX:g}%): "
        f"**{share:.1f}%** of them.\n\n"
        f"Table: `{root / 'confusing_mdp' / 'grid.parquet'}`\n\n"
        f"Reproduce: `{command}`\n",
        key="confusing-mdp-report",
    )
