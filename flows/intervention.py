"""The intervention study (thesis chapters 4-5) as a Prefect flow.

expert -> confounded demonstrations per seed -> graph-conditional policy
(uniform graphs, eq. 4.1) -> each method's rows (policy execution, expert
query, DAgger, dropout) -> a fresh BC refitted on each seed's final graph
(``refits``, vector states) -> interventions table, figures and artifacts, with
the expert, original-BC and confounded-BC levels from the same demonstrations.

Atari (thesis 4.4): a VAE per game and setting, trained once on its own expert
games, turns the confounded frames into latents; the graph-conditional policy,
policy execution, expert query and dropout then run over the latents. On Pong
``representation="objects"`` reads the game's objects off the frames instead
(``causalcore.representation.objects``): five variables, one graph bit each, with a known true graph; with
``representation="regions"`` the score and the digit are regions of the max-pooled frames, masked under the CNN
(``causalcore.representation.regions``, ``causalcore.imitation.region_cnn``): two variables, four graphs, the
levels those of the CNN on the same frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from prefect import flow
from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)
from prefect.futures import as_completed

from causalcore.data import seeds
from causalcore.data.paths import experts_dir as default_experts_dir
from causalcore.data.tables import SCHEMAS, read_parquet
from causalcore.envs.environments import get_spec, state_dims, true_graph
from causalcore.envs.frame_views import frames_label, parse_view, view_name
from causalcore.plots.figures import discovery_figure, intervention_figure, save_figure
from causalcore.representation.objects import OBJECTS, object_groups
from causalcore.representation.objects import VIEW as OBJECTS_VIEW
from causalcore.representation.probes import summary_text
from causalcore.representation.regions import VIEW as REGIONS_VIEW
from causalcore.representation.vae_training import VAEConfig, parse_vae_settings, vae_settings_text
from causalcore.search.discovery import DiscoveryConfig
from causalcore.search.graphs import to_bits
from causalcore.search.suspects import SuspectSubsets, suspects_label
from causalcore.studies.curves import budget_to_reach, curves
from causalcore.studies.defaults import (
    answer_rule,
    bc_config,
    default_suspects,
    discovery_config,
    env_suspects,
    study_defaults,
)
from causalcore.studies.final_answers import final_answers, refit_summary
from causalcore.studies.methods import BY_NAME, DEFAULT_METHODS, METHODS, NO_BUDGET, REFIT_METHODS
from causalcore.studies.stored import READERS, references_folder, study_reader, with_frames_levels
from flows.gail import submit_gail
from flows.intervention_checks import (
    check_pool_size,
    check_representation,
    check_study,
    check_suspects,
)
from flows.shared import (
    artifact_key,
    demos_path,
    expert_sha,
    figure_markdown,
    recorded_tag,
    search_tag,
)
from tasks.bc import clone_and_score_task
from tasks.cache import short_hash, under
from tasks.demos import generate_demos
from tasks.experts import evaluate_expert, verify_expert
from tasks.graph_policy import fit_discovery, train_graph_policy
from tasks.interventions import intervention_rows
from tasks.latent_bc import latent_bc_reference
from tasks.probes import probe_vae
from tasks.random_level import random_return
from tasks.readers import pong_reader
from tasks.refits import refit_graph_policy
from tasks.regions import train_region_policy
from tasks.vae import encode_demos, fit_vae, vae_figures

HELD_OUT_SEED = seeds.HELD_OUT
VAE_SEED = seeds.VAE_FRAMES



@flow(name="interventions", flow_run_name="interventions-{env}", log_prints=True)
def intervention_flow(
    env: str = "mountaincar",
    methods: list[str] = DEFAULT_METHODS,
    seeds: int = 5,
    budget: int | None = None,
    n_demos: int | None = None,
    prior: str = "uniform",
    start: str = "standard",
    n_eval_episodes: int = 20,
    out: str = "results",
    experts: str | None = None,
    gail_steps: int | None = None,
    gail: dict | None = None,
    discovery: dict | None = None,
    latent_dim: int = 30,
    vae: dict | None = None,
    representation: str = "vae",
    demonstrator: str | None = None,
    suspects: str | None = None,
    query_answer: str | None = None,
    pool_size: int | None = None,
) -> dict:
    """Run the chosen intervention methods on the confounded setting of ``env``; write the table and figures.

    "gail" runs GAIL in both settings for ``gail_steps`` environment steps (``gail``: GAILConfig overrides).
    ``prior="disc"``: the policy and q(G), the searches' prior, from causal discovery (eq. 4.2; ``discovery``: its overrides).
    Atari: the state variables are ``latent_dim`` VAE latents (``vae``: VAEConfig overrides), or with
    ``representation="objects"`` (Pong) the objects read off the 32x32 max-pooled frames, or ``"regions"`` (Pong)
    the score and the digit as regions of those frames under the region network.
    ``demonstrator``: "greedy" or "sampled" expert actions in the demonstrations (default per env,
    causalcore.data.collection); the expert's labels for queries and DAgger are always its greedy actions.
    ``suspects``: "all" graphs (the thesis's search), "previous-action" or variable indices: the policy trains on and the
    searches choose among their subsets, the rest kept (causalcore.search.suspects). ``query_answer``: expert query's
    answer rule (``ExpertQueryConfig.answer``). Both default per env. ``pool_size`` (Atari): each seed's demonstrations
    are the first ``n_demos`` samples of a ``pool_size``-sample draw, as the diagnosis's datasets are the first samples of
    its largest draw (None: a draw of ``n_demos``; a game is written as it ends, so the two are other games).
    """
    demonstrator = check_study(env, methods, prior, start, demonstrator, representation)
    check_representation(env, representation)
    suspect_vars = check_suspects(env, suspects := suspects or default_suspects(env), prior, query_answer, methods, representation)
    defaults = study_defaults(env, budget, query_answer, suspects, representation)
    check_pool_size(env, n_demos := n_demos or defaults["n_demos"], pool_size)
    run = StudyRun(env, Path(out), str(default_experts_dir(experts)), start, n_eval_episodes, demonstrator, defaults, suspect_vars,
                   n_vars=len(OBJECTS) if representation == "objects" else None, pool_size=pool_size)

    # 1. The expert and the random policy: the two ends of the normalized score.
    expert_reward, random_reward = run.score_ends(seeds)

    # 1b. Atari: the representation, one VAE for the game's confounded frames (every seed shares it).
    representation = run.representation(representation, vae, latent_dim) if run.image else None

    # 2. Per seed: demonstrations, the two BC references, and the graph-conditional policy (or q(G) with it).
    seeded = run.per_seed(seeds, n_demos, methods, expert_reward, discovery_config(env, discovery) if prior == "disc" else None)

    # 3. Every method on every seed; each task writes its own rows (methods acting with refits: one per candidate first).
    rows = run.method_rows(methods, prior, seeds, n_demos, seeded, gail_steps, gail)

    # 3b. Vector states: a fresh BC on each seed's final graph (one per distinct graph of a seed; the candidates' where refitted).
    df = pd.DataFrame(rows)
    refits = run.refits(df, seeded, n_demos) if not run.image else pd.DataFrame(columns=SCHEMAS["refits"].names)

    # 4. Summary, goal check, figures and artifacts.
    levels = study_levels(seeded, expert_reward, random_reward)
    curve = curves(df, random_reward, expert_reward)
    target = 0.95 * (levels["BC original"] - random_reward) / (expert_reward - random_reward)
    answered = [x for m in methods if m not in NO_BUDGET for x in BY_NAME[m].written_as]
    reach = {m: budget_to_reach(curve, m, target) for m in answered}  # GAIL: in environment steps
    figures = run.figures(curve, levels, methods, prior)
    representation = representation_result(representation, figures)
    learned = run.learned(seeded, n_demos, figures)
    command = reproduce_command(
        env=env, methods=methods, seeds=seeds, budget=budget, n_demos=n_demos, prior=prior, start=start, n_eval_episodes=n_eval_episodes,
        out=str(run.root), gail_steps=gail_steps, gail=gail, discovery=discovery,
        latent_dim=latent_dim if run.image and not run.reader else None, vae=vae, demonstrator=demonstrator, suspects=suspects,
        query_answer=query_answer, representation=representation_flag(run), pool_size=pool_size,
    )
    refit = refit_summary(df, refits)
    publish(env, curve, levels, reach, target, figures, command, representation, learned, prior, refit)
    return {"rows": len(df), "curve": curve, "levels": levels, "reach": reach, "target": target, "figures": [str(f) for f in figures],
            "vae": representation, "discovery": learned, "refit": refit}


def representation_result(futures: tuple | None, figures: list[Path]) -> dict | None:
    """Atari: the representation's record, report and probes (``StudyRun.representation``'s futures) in one dict, their
    figures added to ``figures``; None for vector states."""
    if futures is None:
        return None
    record, report, probes = futures
    out = {**record.result(), **(report.result() if report is not None else {"figures": []}), **({"probes": probes.result()} if probes is not None else {})}
    figures += [Path(f) for f in out["figures"]] + ([Path(out["probes"]["figure"])] if probes is not None else [])
    return out


def study_levels(seeded: Seeded, expert_reward: float, random_reward: float) -> dict[str, float]:
    """The reference levels: the expert, BC in both settings, the random policy. Over a reader of Pong's frames the
    methods are held to its own BC levels (over the objects; the CNN on the regions' frames); the CNN's on the area
    frames stand beside them where the study ran it."""

    def mean_reward(futures: list, setting: str) -> float:
        refs = pd.DataFrame([f.result() for f in futures])
        return float(refs[refs.setting == setting].reward.mean())

    bc = {f"BC {setting}": mean_reward(seeded.references, setting) for setting in ("original", "confounded") if seeded.references}
    if not seeded.latent_references:
        return {"expert": expert_reward, **bc, "random": random_reward}
    over = {f"BC {setting}": mean_reward(seeded.latent_references, setting) for setting in ("original", "confounded")}
    return {**with_frames_levels({"expert": expert_reward, **over}, bc), "random": random_reward}


@dataclass
class Seeded:
    """What every seed's methods start from: its demonstrations, BC references and graph-conditional policy."""

    pools: dict = field(default_factory=dict)
    references: list = field(default_factory=list)
    policies: dict = field(default_factory=dict)
    discovery_rows: list = field(default_factory=list)
    run_tag: str = ""
    candidates: dict = field(default_factory=dict)  # seed -> (refit futures, {graph: refit .pt}) for REFIT_METHODS
    latent_references: list = field(default_factory=list)  # over a reader: its own BC levels, both settings


class StudyRun:
    """The steps of one intervention study: its tasks (results under ``root``) and the names of their files."""

    def __init__(self, env: str, root: Path, experts_path: str, start: str, n_eval_episodes: int, demonstrator: str, defaults: dict,
                 suspects: tuple[int, ...] | None = None, n_vars: int | None = None, pool_size: int | None = None):
        self.env, self.root, self.experts_path, self.start, self.suspects = env, root, experts_path, start, suspects
        self.pool_size = pool_size or 0  # each seed's training samples are the first of a draw this long (0: of their own size)
        self.n_eval_episodes, self.demonstrator, self.defaults = n_eval_episodes, demonstrator, defaults
        self.recorded = recorded_tag(demonstrator, env)
        self.image = get_spec(env).state == "image"
        (self.demos_task, self.expert_eval_task, self.clone_task, self.policy_task, self.rows_task, self.random_task,
         self.discovery_task, self.refit_task, self.latent_bc_task) = under(
            root, generate_demos, evaluate_expert, clone_and_score_task, train_graph_policy, intervention_rows, random_return, fit_discovery,
            refit_graph_policy, latent_bc_reference,
        )
        self.vae_task, self.vae_figures_task, self.encode_task, self.probe_task, self.reader_task, self.region_policy_task = under(
            root, fit_vae, vae_figures, encode_demos, probe_vae, pong_reader, train_region_policy)
        self.sha = expert_sha(verify_expert(env, experts_path))
        self.bc = bc_config(env)
        self.graph_bc = replace(self.bc, **defaults["graph_bc"])  # every graph at once needs more capacity and steps
        self.region_bc = replace(self.bc, **defaults.get("region_bc", {}))  # the region network: the CNN's, more passes
        self.latent_bc = self.graph_bc  # BC over a representation's variables: that network on the all-ones graph alone
        # ``n_vars``: the representation's variables where they are not the state's (Pong's objects)
        self.space = None if suspects is None else SuspectSubsets(n_vars or state_dims(env, "confounded")[0], suspects)
        if self.space is not None:  # the network trains on the search's candidates alone (issue 16: it acts well on those)
            self.graph_bc = replace(self.graph_bc, graphs="listed", listed=self.space.bit_strings(), keep=None)
        self.vae_record, self.vae_tag, self.view = None, "", None
        self.objects: tuple[int, ...] | None = None  # representation "objects": each value's object (the policy's groups)
        self.reader = ""  # the reader of Pong's frames the study runs over ("objects", "regions"; "" a VAE or the state)
        self.drawn: dict[tuple, object] = {}  # each demonstration set's future, submitted once (concurrent twins would both draw it)

    def sized(self, n: int, kind: str = "train") -> str:
        """A file name's size: a training set's ``n``, and the draw it is the first samples of (``pool_size``)."""
        return f"n{n}-pool{self.pool_size}" if self.pool_size and kind == "train" else f"n{n}"

    def demos(self, kind: str, n: int, seed: int, *, demonstrator: bool = True, view: str | None = None):
        """One demonstration set; ``view`` (Atari): its states also stored in that frame view, in a file of its own.
        A training set is drawn ``pool_size`` long where that is set: its tasks read its first ``n`` samples."""
        n = self.pool_size if kind == "train" and self.pool_size else n
        key = (kind, n, seed, demonstrator, view)
        if key not in self.drawn:
            self.drawn[key] = self.submit_demos(kind, n, seed, demonstrator, view)
        return self.drawn[key]

    def submit_demos(self, kind: str, n: int, seed: int, demonstrator: bool, view: str | None):
        extra = (self.demonstrator,) if demonstrator else ()
        if view is None:
            path = demos_path(self.root, self.env, self.start, kind, seed, n, self.sha, *extra)
            return self.demos_task.submit(self.env, kind, n, seed, self.start, self.experts_path, self.sha, path, *extra)
        who = extra or ("greedy",)
        path = demos_path(self.root, self.env, self.start, kind, seed, n, self.sha, *who, view=view)
        return self.demos_task.submit(self.env, kind, n, seed, self.start, self.experts_path, self.sha, path, *who, view=view)

    def score_ends(self, n_seeds: int) -> tuple[float, float]:
        """The expert's reward on held-out episodes and the random policy's over the seeds' evaluation episodes."""
        env, start, n_eval = self.env, self.start, self.n_eval_episodes
        expert_reward = self.expert_eval_task(env, self.experts_path, self.sha, n_eval, HELD_OUT_SEED, start)["mean"]
        capped = dict(max_steps=self.defaults["budget"].max_steps) if self.image else {}  # Atari: games as long as the imitator's
        random_reward = float(np.mean([self.random_task(env, n_eval, s, start, **capped) for s in range(n_seeds)]))
        if not expert_reward > random_reward:  # the normalized score (R - R_random) / (R_expert - R_random) needs a gap
            raise ValueError(f"{env}: the expert ({expert_reward:.1f}) does not beat a random policy ({random_reward:.1f}); scores cannot be normalized")
        return expert_reward, random_reward

    def representation(self, kind: str, vae: dict | None, latent_dim: int):
        """Atari: the VAE over the game's confounded frames, its report, and its probes against the RAM (futures);
        ``kind`` "objects": Pong's object reader, its probes, no report (it has no decoder to draw); "regions": the
        region reader alone (its values are the frames' pixels, nothing to probe)."""
        n_frames = self.defaults["vae"]["n_frames"]
        if kind in READERS:  # a reader of Pong's frames: nothing to fit
            self.reader, self.vae_tag = kind, short_hash(kind, self.start, self.sha)
            self.view = view_name(*(OBJECTS_VIEW if kind == "objects" else REGIONS_VIEW))
            self.vae_record = self.reader_task.submit(self.env, kind, model_path=str(self.root / "models" / self.env / f"{kind}-{self.vae_tag}.pt"))
        if kind == "regions":
            return self.vae_record, None, None
        if kind == "objects":
            self.objects = object_groups()
            frames = self.demos("vae", n_frames, VAE_SEED, demonstrator=False, view=self.view)
            probes = self.probe_task.submit(self.env, "confounded", self.vae_record, config=None, frames_path=frames, n_frames=n_frames,
                                            out_path=str(self.root / "probes" / self.env / f"objects-confounded-{self.vae_tag}.parquet"),
                                            figures_dir=str(self.root / "figures"))  # fmt: skip
            return self.vae_record, None, probes
        vae_cfg = VAEConfig(**{**self.defaults["vae"]["config"], **(vae or {}), "latent_dim": latent_dim})
        vae_cfg.check_study_frames()
        self.vae_tag = short_hash(vae_cfg, n_frames, self.start, self.sha)
        self.view = view_name(vae_cfg.size, vae_cfg.downsample)  # None: the imitator's 32x32 area frames
        frames = self.demos("vae", n_frames, VAE_SEED, demonstrator=False, view=self.view)
        self.vae_record = self.vae_task.submit(self.env, "confounded", frames, n_frames, config=vae_cfg,
                                               model_path=str(self.root / "models" / self.env / f"vae-confounded-{self.vae_tag}.pt"))
        report = self.vae_figures_task.submit(self.env, "confounded", self.vae_record, frames, n_frames, str(self.root / "figures"))
        probes = self.probe_task.submit(self.env, "confounded", self.vae_record, config=vae_cfg, frames_path=frames, n_frames=n_frames,
                                        out_path=str(self.root / "probes" / self.env / f"vae-confounded-{self.vae_tag}.parquet"),
                                        figures_dir=str(self.root / "figures"))  # fmt: skip
        return self.vae_record, report, probes

    def per_seed(self, n_seeds: int, n_demos: int, methods: list[str], expert_reward: float, disc: DiscoveryConfig | None) -> Seeded:
        env, root, latent = self.env, self.root, [self.vae_tag] if self.image else []
        test = self.demos("test", 5000, HELD_OUT_SEED)
        model_tag = short_hash(self.graph_bc, self.start, self.sha, *self.recorded, *latent)  # the policy and the references do not depend on the budgets
        ref_tag = short_hash(self.bc, self.n_eval_episodes, self.start, self.sha, *self.recorded)
        tag = short_hash(self.bc, self.graph_bc, self.defaults["budget"], self.n_eval_episodes, self.start, self.sha, *self.recorded, *latent)
        out = Seeded(run_tag=tag if disc is None else short_hash(tag, disc))  # runs with another q(G) keep their own files
        for seed in range(n_seeds):
            # regions: the pool with its max-pooled view, which the region network and its levels read (one draw, not two)
            pool = out.pools[seed] = self.demos("train", n_demos, seed, **({"view": self.view} if self.reader == "regions" else {}))
            for setting in ("original", "confounded") if self.reader != "regions" else ():  # regions: the CNN's levels on their frames
                path = root / references_folder("", self.pool_size) / env / f"{setting}-{self.sized(n_demos)}-seed{seed}-{ref_tag}.parquet"
                out.references.append(
                    self.clone_task.submit(env, setting, n_demos, seed, pool, test, bc=self.bc, n_eval_episodes=self.n_eval_episodes, start=self.start,
                                           expert_reward=expert_reward, row_path=str(path), demonstrator=self.demonstrator)
                )
            if self.reader == "objects":  # the levels over the objects: BC on them in both settings
                out.latent_references += self.latent_references(seed, n_demos, expert_reward)
            if self.reader == "regions":
                out.latent_references += self.region_references(seed, n_demos, expert_reward)
            if set(methods) - {"gail"}:  # GAIL needs no graph-conditional policy
                out.policies[seed] = self.graph_policy(seed, n_demos, pool, disc, out, model_tag)
        return out

    def latent_pool(self, setting: str, kind: str, n: int, seed: int):
        """A demonstration set encoded by the representation in ``setting`` (a future): its states in the representation's view."""
        viewed = self.demos(kind, n, seed, **({} if self.view is None else {"view": self.view}))
        path = self.root / "latents" / self.env / f"{kind}-{setting}-{self.sized(n, kind)}-seed{seed}-{self.vae_tag}.parquet"
        if kind == "train" and setting == "confounded":  # the graph-conditional policy's pool, under its own name
            path = self.root / "latents" / self.env / f"train-{self.sized(n)}-seed{seed}-{self.vae_tag}.parquet"
        return self.encode_task.submit(self.env, setting, n, seed, viewed, self.vae_record, str(path))

    def latent_references(self, seed: int, n_demos: int, expert_reward: float) -> list:
        """BC (all-ones graph) over the representation's variables in both settings: the levels its methods are held to."""
        tag = short_hash(self.latent_bc, self.n_eval_episodes, self.defaults["budget"].max_steps, self.sha, self.vae_tag)
        return [
            self.latent_bc_task.submit(
                self.env, setting, n_demos, seed, self.latent_pool(setting, "train", n_demos, seed), self.latent_pool(setting, "test", 5000, HELD_OUT_SEED),
                self.vae_record, bc=self.latent_bc, n_eval_episodes=self.n_eval_episodes, max_steps=self.defaults["budget"].max_steps,
                expert_reward=expert_reward, demonstrator=self.demonstrator,
                row_path=str(self.root / references_folder(self.reader, self.pool_size) / self.env / f"{setting}-{self.sized(n_demos)}-seed{seed}-{tag}.parquet"),
            )
            for setting in ("original", "confounded")
        ]

    def region_references(self, seed: int, n_demos: int, expert_reward: float) -> list:
        """The CNN imitator on the max-pooled frames the regions lie on, in both settings: the levels of a study over them
        (the same frames, the same games as the region network's)."""
        tag = short_hash(self.bc, self.n_eval_episodes, self.start, self.sha, *self.recorded, self.view)
        pool, test = self.demos("train", n_demos, seed, view=self.view), self.demos("test", 5000, HELD_OUT_SEED, view=self.view)
        return [
            self.clone_task.submit(self.env, setting, n_demos, seed, pool, test, bc=self.bc, n_eval_episodes=self.n_eval_episodes, start=self.start,
                                   expert_reward=expert_reward, demonstrator=self.demonstrator, imitator_view=self.view,
                                   row_path=str(self.root / references_folder(self.reader, self.pool_size) / self.env / f"{setting}-{self.sized(n_demos)}-seed{seed}-{tag}.parquet"))
            for setting in ("original", "confounded")
        ]

    def graph_policy(self, seed: int, n_demos: int, pool, disc: DiscoveryConfig | None, out: Seeded, model_tag: str):
        env, models = self.env, self.root / "models" / self.env
        if disc is not None:  # q(G) jointly with the policy, from the demonstrations alone
            stem = models / f"{self.sized(n_demos)}-seed{seed}-{out.run_tag}"
            out.discovery_rows.append(self.root / "discovery" / env / f"{self.sized(n_demos)}-seed{seed}-{out.run_tag}.parquet")
            return self.discovery_task.submit(
                env, n_demos, seed, pool, config=disc, model_path=f"{stem}-disc-policy.pt", discovery_path=f"{stem}-discovery.pt",
                row_path=str(out.discovery_rows[-1]), demonstrator=self.demonstrator,
            )
        if self.reader == "regions":  # the region network on the confounded frames themselves, every graph at once
            tag = short_hash(self.region_bc, self.start, self.sha, *self.recorded, self.vae_tag)
            return self.region_policy_task.submit(env, n_demos, seed, self.demos("train", n_demos, seed, view=self.view),
                                                  self.demos("test", 5000, HELD_OUT_SEED, view=self.view), bc=self.region_bc,
                                                  model_path=str(models / f"region-policy-{self.sized(n_demos)}-seed{seed}-{tag}.pt"))
        if self.image:  # the policy over the latents of the confounded frames
            # The same games as ``pool`` (same seeds), their states also in the VAE's view where it has its own;
            # the BC references keep the plain pool, so their files and caches are the same either way.
            latent_pool = self.latent_pool("confounded", "train", n_demos, seed)
            grouped = {} if self.objects is None else {"groups": self.objects}
            return self.policy_task.submit(env, n_demos, seed, latent_pool, bc=self.graph_bc,
                                           model_path=str(models / f"latent-graph-policy-{self.sized(n_demos)}-seed{seed}-{model_tag}.pt"), latent=True,
                                           **grouped)
        return self.policy_task.submit(env, n_demos, seed, pool, bc=self.graph_bc, model_path=str(models / f"graph-policy-n{n_demos}-seed{seed}-{model_tag}.pt"))

    def method_rows(self, methods: list[str], prior: str, n_seeds: int, n_demos: int, seeded: Seeded, gail_steps, gail) -> list[dict]:
        env, root = self.env, self.root
        if set(methods) & set(REFIT_METHODS):
            seeded.candidates = {seed: self.candidate_refits(seed, n_demos, seeded.pools[seed]) for seed in range(n_seeds)}
        futures = [
            self.rows_task.submit(
                env, method, prior, seed, n_demos, seeded.policies[seed], seeded.pools[seed], self.experts_path, self.sha, budget=self.defaults["budget"], bc=self.bc,
                n_eval_episodes=self.n_eval_episodes, start=self.start,
                row_path=str(root / "interventions" / env / f"{method}-{prior}-{self.sized(n_demos)}-seed{seed}-{seeded.run_tag}.parquet"),
                **({"vae": self.vae_record} if self.image else {}), demonstrator=self.demonstrator, pool_size=self.pool_size,
                **({"suspects": self.suspects} if self.suspects is not None else {}),
                **({"refits": seeded.candidates[seed][1], "wait_for": seeded.candidates[seed][0]} if BY_NAME[method].needs_refits else {}),
            )
            for seed in range(n_seeds)
            for method in methods
            if BY_NAME[method].rows is not None
        ]
        if "gail" in methods:
            futures += submit_gail(root, env, n_seeds, seeded.pools, n_demos, gail_steps, gail, self.n_eval_episodes, self.start, self.sha, self.demonstrator)
        progress = create_progress_artifact(
            0.0, key=artifact_key("interventions", env, prior, "progress"), description=f"interventions {env}: method x seed runs done"
        )
        rows = []
        for done, future in enumerate(as_completed(futures), start=1):
            rows.extend(future.result())
            update_progress_artifact(progress, 100.0 * done / len(futures))
        return rows

    def refits(self, rows: pd.DataFrame, seeded: Seeded, n_demos: int) -> pd.DataFrame:
        """The refits rows: plain BC (the study's BC config) on each distinct final graph of each seed, and on every
        candidate of the seeds whose methods acted with refits (those ran before: cache hits)."""
        candidates = [(seed, graph) for seed, (_, paths) in seeded.candidates.items() for graph in paths]
        answers = list(final_answers(rows)[["seed", "graph"]].itertuples(index=False, name=None)) + candidates
        futures = [self.refit(n_demos, int(seed), graph, seeded.pools[int(seed)]) for seed, graph in dict.fromkeys(answers)]
        return pd.DataFrame([f.result() for f in futures], columns=SCHEMAS["refits"].names)

    def refit(self, n_demos: int, seed: int, graph: str, pool):
        """Plain BC on the columns ``graph`` keeps of a seed's pool (a future): its ``refits`` row, the policy beside it."""
        return self.refit_task.submit(self.env, n_demos, seed, graph, pool, bc=self.bc, n_eval_episodes=self.n_eval_episodes, start=self.start,
                                      row_path=str(self.refit_path(n_demos, seed, graph)))

    def refit_path(self, n_demos: int, seed: int, graph: str) -> Path:
        tag = short_hash(self.bc, self.n_eval_episodes, self.start, self.sha, *self.recorded)  # as the references: no budget, no graph net
        return self.root / "refits" / self.env / f"n{n_demos}-seed{seed}-{graph}-{tag}.parquet"

    def candidate_refits(self, seed: int, n_demos: int, pool) -> tuple[list, dict[str, str]]:
        """A refit on every candidate of the search (the suspects' subsets), for the methods that act with them:
        the futures, and each graph's policy file (``.pt`` beside its row), the rows task's input."""
        graphs = self.space.bit_strings()
        futures = [self.refit(n_demos, seed, g, pool) for g in graphs]
        return futures, {g: str(self.refit_path(n_demos, seed, g).with_suffix(".pt")) for g in graphs}

    def figures(self, curve: pd.DataFrame, levels: dict, methods: list[str], prior: str) -> list[Path]:
        figures = []
        for axis, spent in (("n_episodes", "episodes"), ("n_queries", "queries")):
            chosen = [m for m in METHODS if m in methods and BY_NAME[m].budget == spent]
            if chosen:
                fig = intervention_figure(curve[curve.method.isin(chosen + [m for m in NO_BUDGET if m in methods])], levels, axis, title=self.env, flat=NO_BUDGET)
                searched = search_tag(suspects_label(self.suspects), answer_rule(self.defaults["budget"]), self.reader, self.pool_size)  # other searches keep theirs
                figures.append(save_figure(fig, self.root / "figures" / f"interventions_{self.env}_{axis}_{prior}{searched}.png"))
        return figures

    def learned(self, seeded: Seeded, n_demos: int, figures: list[Path]) -> list[str]:
        """disc: q(G) as this run's fits wrote it, read back from Parquet (and its figure, added to ``figures``)."""
        if not seeded.discovery_rows:
            return []
        for future in seeded.policies.values():
            future.result()
        fits = pd.concat([read_parquet(path).to_pandas() for path in seeded.discovery_rows], ignore_index=True)
        if fits.graph_probs.notna().all():
            fig = discovery_figure(fits, to_bits(true_graph(self.env, "confounded")), float(fits.sparsity.iloc[0]), title=self.env)
            figures.append(save_figure(fig, self.root / "figures" / f"discovery_{self.env}_n{n_demos}.png"))
        return discovery_lines(fits)


def discovery_lines(rows: pd.DataFrame) -> list[str]:
    """What the learned q(G) says, over seeds (the ``discovery`` rows): mass on the true graph and on
    the nuisance-free graphs, beside the uniform prior and the sparsity prior alone; the mode."""
    from causalcore.studies.statistics import standard_error

    def mean_se(column: str) -> str:
        return f"{rows[column].mean():.3f} ± {standard_error(rows[column]):.3f}"

    modes = ", ".join(f"{m} ({c})" for m, c in rows["mode"].value_counts().items())
    return [
        f"q(G) on the true graph: {mean_se('p_true_graph')} (uniform {rows.uniform_true_graph.iloc[0]:.3g}, "
        f"sparsity prior alone {rows.prior_true_graph.iloc[0]:.3g})",
        f"q(G) on nuisance-free graphs: {mean_se('p_nuisance_free')} (uniform {rows.uniform_nuisance_free.iloc[0]:.3g}, "
        f"sparsity prior alone {rows.prior_nuisance_free.iloc[0]:.3g})",
        f"mode of q(G): the true graph on {int(rows.mode_is_true.sum())} of {len(rows)} seeds; modes {modes}",
    ]


def true_graph_text(share: float) -> str:
    """The share of seeds on the true graph; "—" where there is none to be on (latents) or no graph (DAgger, GAIL)."""
    return "—" if share != share else f"{share:.0%}"


def reproduce_command(*, env, methods, seeds, budget, n_demos, prior, start, n_eval_episodes, out, gail_steps, gail, discovery,
                      latent_dim, vae, demonstrator, suspects="all", query_answer=None, representation=None, pool_size=None) -> str:
    """The ``ccil intervene`` command of this run, or the flow call where the CLI has no flag for a setting."""
    discovery = dict(discovery or {})
    flags = {"--likelihood-weight": discovery.pop("likelihood_weight", None), "--discovery-variant": discovery.pop("variant", None)}
    vae_text = cli_vae_text(vae) if vae else None
    if vae_text is not None:  # settings --vae can pass
        flags["--vae"], vae = vae_text, None
    if gail or vae or discovery:  # overrides the CLI cannot pass
        return (f"python -c \"from flows.intervention import intervention_flow; intervention_flow(env={env!r}, methods={list(methods)!r}, "
                f"seeds={seeds}, budget={budget!r}, n_demos={n_demos}, prior={prior!r}, start={start!r}, n_eval_episodes={n_eval_episodes}, "
                f"out={out!r}, gail_steps={gail_steps!r}, gail={gail!r}, discovery={discovery or None!r}, "
                f"{'' if latent_dim is None else f'latent_dim={latent_dim}, '}vae={vae!r}, demonstrator={demonstrator!r}, suspects={suspects!r}, "
                f"query_answer={query_answer!r}{'' if representation is None else f', representation={representation!r}'}"
                f"{'' if pool_size is None else f', pool_size={pool_size}'})\"")
    flags.update({"--budget": budget, "--gail-steps": gail_steps, "--latent-dim": latent_dim,
                  "--suspect": suspects_flag(env, suspects, representation or "vae"),
                  "--query-answer": query_answer_flag(env, query_answer), "--representation": representation,
                  "--pool-size": pool_size})
    if list(methods) == ["gail"] and gail_steps is not None:  # GAIL alone takes its steps as --budget
        flags.update({"--budget": gail_steps, "--gail-steps": None})
    extra = "".join(f" {flag} {value}" for flag, value in flags.items() if value is not None)
    return (f"ccil intervene --env {env} --method {','.join(methods)} --seeds {seeds} --n-demos {n_demos} --prior {prior} "
            f"--start {start} --eval-episodes {n_eval_episodes} --demonstrator {demonstrator}{extra} --out {out}")


def representation_flag(run: StudyRun) -> str | None:
    """``--representation``'s value where it is not the default (the VAE), else None."""
    return run.reader or None


def suspects_flag(env: str, suspects: str, representation: str = "vae") -> str | None:
    """``--suspect``'s value where ``suspects`` is not what the environment searches by default (None where it is)."""
    return None if env_suspects(env, suspects, representation) == env_suspects(env, None, representation) else suspects


def query_answer_flag(env: str, answer: str | None) -> str | None:
    """``--query-answer``'s value where ``answer`` is not the environment's own rule (None where it is)."""
    return None if answer is None or answer == answer_rule(study_defaults(env)["budget"]) else answer


def cli_vae_text(vae: dict) -> str | None:
    """``--vae``'s text for these VAE overrides, or None where the flag cannot say them (a tuple field)."""
    text = vae_settings_text(vae)
    try:
        return text if parse_vae_settings(text) == vae else None
    except ValueError:
        return None


def refit_text(curve_row, refit: pd.DataFrame | None, final_budget: dict) -> str:
    """The refit's reward beside a method's final budget ("—" elsewhere, and for methods that answer with a policy)."""
    if refit is None or final_budget.get((curve_row.method, curve_row.prior)) != curve_row.budget:
        return "—"
    match = refit[(refit.method == curve_row.method) & (refit.prior == curve_row.prior)]
    if not len(match) or np.isnan(match.refit_mean.iloc[0]):
        return "—"
    return f"{match.refit_mean.iloc[0]:.1f} ± {match.refit_se.iloc[0]:.1f}"


def publish(env, curve, levels, reach, target, figures, command, representation=None, learned=(), prior="uniform", refit=None) -> None:
    final_budget = curve.groupby(["method", "prior"]).budget.max().to_dict()
    # "reward" is the shared graph-conditional network acting with the answer (the curves, the goal check; for
    # policy-execution-refits the answer's refit, which also acted in the search); "refit reward" is a fresh BC on
    # each seed's final graph (causalcore.studies.refit).
    table = [
        {
            "method": r.method,
            "prior": r.prior,
            "budget": int(r.budget),
            "seeds": int(r.n_seeds),
            "reward": f"{r.reward_mean:.1f} ± {r.reward_se:.1f}",
            "normalized": f"{r.normalized_mean:.2f} ± {r.normalized_se:.2f}",
            "true graph": true_graph_text(r.true_graph),
            "refit reward": refit_text(r, refit, final_budget),
        }
        for r in curve.itertuples()
    ]
    create_table_artifact(table, key=artifact_key("interventions", env, prior), description=f"Interventions on confounded {env}: mean ± standard error over seeds")
    lines = "\n".join(f"- {k}: {v:.1f}" for k, v in levels.items())
    reached = "\n".join(f"- {m}: {'not within the budget' if np.isnan(b) else int(b)}" for m, b in reach.items())
    images = "".join(figure_markdown(f, f.stem) for f in figures)
    latents, how = "", "with the true graph"
    if representation is not None and study_reader(representation.get("representation", "")) == "regions":
        latents = (
            f"State variables: Pong's score and digit as regions ({', '.join(representation['objects'])}) of the "
            f"{frames_label(parse_view(representation['view']))} frames, masked under the CNN (causalcore.imitation.region_cnn); "
            "the BC levels are the CNN imitator's on the same frames.\n\n"
        )
    elif representation is not None and "objects" in representation:
        r = representation
        latents = (
            f"State variables: Pong's objects ({', '.join(r['objects'])}) read off the {frames_label(parse_view(r['view']))} frames, "
            f"{r['latent_dim']} values (causalcore.representation.objects; the BC references see the imitator's 32x32 area frames).\n\n"
            f"Probes against the emulator's RAM (held-out episodes): {summary_text(r['probes']['summary'][0])}.\n\n"
        )
    elif representation is not None:
        how = "by the score alone (no true graph over latents)"
        r = representation
        seen = "" if "view" not in r else f" of the {frames_label(parse_view(r['view']))} frames (the BC references see the imitator's 32x32 area frames)"
        latents = (
            f"State variables: {r['latent_dim']} VAE latents{seen} (reconstruction MSE {r['recon_mse']:.4f}, "
            f"mean-image MSE {r['pixel_variance']:.4f}). The previous action is best predicted by z{r['digit_dim']} "
            f"(I = {r['digit_mi']:.2f} nats, accuracy {r['digit_accuracy']:.0%}, chance {r['chance']:.0%}); "
            "Figures: reconstructions and latent traversals below.\n\n"
            f"Probes against the emulator's RAM (held-out episodes): {summary_text(r['probes']['summary'][0])}.\n\n"
        )
    if refit is not None and len(refit):
        latents += ("Final answers, the shared network acting with each seed's graph against a fresh BC refitted on it "
                    "(mean ± standard error over seeds):\n" + "\n".join(
                        f"- {r.method}: shared {r.reward_mean:.1f} ± {r.reward_se:.1f}, refit {r.refit_mean:.1f} ± {r.refit_se:.1f}"
                        for r in refit.itertuples()) + "\n\n")
    if learned:
        latents += "Variational causal discovery (eq. 4.2), mean ± standard error over seeds:\n" + "\n".join(f"- {x}" for x in learned) + "\n\n"
    create_markdown_artifact(
        f"# Interventions: {env} ({prior} prior)\n\n{latents}Reference levels:\n{lines}\n\n"
        f"Budget to reach 95% of original-BC's normalized score ({target:.2f}) {how}:\n{reached}\n\n{images}\n\n"
        f"Reproduce: `{command}`\n",
        key=artifact_key("interventions", env, prior, "report"),
    )
