"""Per-environment defaults of every study, in one place, as frozen typed configs.

Measured, not tuned per seed (docs/protocols.md says why). An environment without an
entry (``gym:ENV_ID``) gets ``GENERIC``; a config's ``overrides`` replace
single fields and are validated by the config itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from causalcore.envs.atari import MAX_EPISODE_STEPS
from causalcore.envs.environments import get_spec, state_dims
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.gail_config import GAILConfig
from causalcore.search.discovery import DiscoveryConfig
from causalcore.search.expert_query import ExpertQueryConfig
from causalcore.search.parsimony import CYCLIC_MAX_GRAPHS
from causalcore.search.policy_execution import PolicyExecutionConfig
from causalcore.search.suspects import parse_suspects

ATARI_GAMES = ("pong", "enduro", "upndown")


@dataclass(frozen=True, kw_only=True)
class StudyBudget:
    """The intervention study's budgets: policy execution's episodes, expert query's label counts and
    exploration episodes, DAgger's labels and rounds; ``max_steps`` caps Atari games.
    ``policy_execution`` says how policy execution spends its episodes (None: the thesis's Algorithm 3);
    ``expert_query`` which states expert query may ask about (None: the thesis's Algorithms 1 and 2)."""

    episodes: int
    query_counts: tuple[int, ...]
    mix_episodes: int
    dagger_queries: int | None = None
    dagger_rounds: int | None = None
    max_steps: int | None = None
    policy_execution: PolicyExecutionConfig | None = None
    expert_query: ExpertQueryConfig | None = None

    def capped(self, budget: int | None) -> StudyBudget:
        """``budget`` caps episodes (policy execution) and queries (the others)."""
        if budget is None:
            return self
        counts = tuple(q for q in self.query_counts if q < budget) + (budget,)
        return replace(self, episodes=budget, query_counts=counts, dagger_queries=budget)

    def to_dict(self) -> dict:
        """As the tasks take it, and as result file names hash it: the budgets this environment has."""
        out = {name: getattr(self, name) for name in ("episodes", "query_counts", "mix_episodes", "dagger_queries", "dagger_rounds", "max_steps")}
        out["query_counts"] = list(self.query_counts)
        out["policy_execution"] = None if self.policy_execution is None else self.policy_execution.to_dict()
        out["expert_query"] = None if self.expert_query is None else self.expert_query.to_dict()
        return {k: v for k, v in out.items() if v is not None}


@dataclass(frozen=True, kw_only=True)
class EnvDefaults:
    """What every study of one environment starts from."""

    bc: BCConfig = field(default_factory=BCConfig)  # plain behavioural cloning (diagnosis, references, DAgger)
    diagnosis_sizes: tuple[int, ...] = (1000, 5000, 20000)  # the diagnosis sweep's dataset sizes (samples)
    diagnosis_seeds: int = 5
    demonstrator: str = "greedy"  # how the expert acts while recorded (causalcore.data.collection)
    n_demos: int = 2000  # the intervention study's confounded demonstrations
    budget: StudyBudget = field(default_factory=lambda: StudyBudget(episodes=30, query_counts=(10, 20, 50, 100, 200, 500), mix_episodes=10, dagger_queries=5000, dagger_rounds=20))
    graph_bc: dict = field(default_factory=lambda: dict(steps=4000))  # BC overrides of the graph-conditional policy (every graph at once)
    discovery: DiscoveryConfig = field(default_factory=DiscoveryConfig)
    gail: GAILConfig = field(default_factory=GAILConfig)
    gail_steps: int = 200_000  # GAIL's budget of environment steps
    vae_frames: int | None = None  # Atari: the VAE's own expert frames
    vae: dict = field(default_factory=dict)  # Atari: VAEConfig overrides
    region_bc: dict = field(default_factory=dict)  # Pong's regions: BC overrides of the region network (every graph at once)
    # The searches' hypotheses (causalcore.search.suspects): "all" graphs, or the subsets of named suspects.
    suspects: str = "all"
    # How policy execution spends its episodes where the hypotheses are few enough to play each several times (named
    # suspects, at most CYCLIC_MAX_GRAPHS candidates; causalcore.search.parsimony); None: as ``budget`` says everywhere.
    few_candidates: PolicyExecutionConfig | None = None


GENERIC = EnvDefaults()
# Atari over VAE latents (a CPU-sized diagnosis: the thesis's sizes are 1000, 10000, 200000, 250000,
# 800000, Fig 3.3): full games (capped at max_steps agent steps) cost far more than a
# MountainCar episode, so fewer episodes.
ATARI = EnvDefaults(
    # The CNN imitator's budget grows with the data: 30 passes (a 30,000-sample pool at 32 passes learned Pong, issue
    # 17; 6 did not), at least 500 steps of 256 (the former 2,000 steps of 64 in samples) for the smallest sizes.
    # Batch 256 with a bfloat16 forward pass trained about 4x faster than batch 64 in float32 on one thread
    # (bench/bench_atari.py); on 10,000 Pong samples its held-out loss was lower after 20 passes (1.24 against
    # 2.06, where batch 64 over-fits) and higher after 4 (1.65 against 1.47, still on the action prior's plateau).
    # No early stopping: with validation 0.15, every 50 steps, patience 5 (Pong, 3,000 and 20,000 samples, 2 seeds,
    # 5 games) it never stopped early at 20,000 (best step within 60 of the 2,109 trained on the 85% left; held-out
    # losses 0.144 and 0.191 against 0.137 and 0.211 for the 30 passes on all of them, confounded and original); at
    # 3,000 one game holds most of the data, so it could hold out only that game's tail, whose loss followed the
    # training loss (0.34 against a held-out 1.33, confounded) and missed the over-fitting (3 of 4 imitators ran to
    # the end, one stopped on the action prior's plateau); every imitator there lost every point either way.
    # 30 passes are short of the validation optimum at 20,000: with at most 60 (seed 0 alone) it kept steps 2,450
    # and 3,050 (35 and 43 passes) and held-out losses 0.107 and 0.161 (confounded, original; 0.148 and 0.233 here).
    bc=BCConfig(batch_size=256, steps=500, epochs=30, precision="bfloat16"),
    n_demos=10_000,
    budget=StudyBudget(episodes=20, query_counts=(10, 20, 50, 100, 200, 500), mix_episodes=4, max_steps=MAX_EPISODE_STEPS),
    graph_bc=dict(steps=10_000, hidden=256),
    vae_frames=20_000,
    vae=dict(steps=5000),
    # The region network (causalcore.imitation.region_cnn) over Pong's four graphs of score and digit: at BC's own 30
    # passes its held-out loss was worse than BC's (0.163 against 0.094, 25,000 samples, seed 0); at 60 it matched BC
    # (0.036 on graphs 11 and 10 against BC's 0.045 and 0.049, 50,000 samples, seeds 0-3; bench/pong_regions.py).
    region_bc=dict(epochs=60),
)
HOPPER_GYM = EnvDefaults(
    bc=BCConfig(hidden=256, steps=5000, batch_size=256),
    # Fig 3.3 spans 100..300,000 samples (--sizes 100,500,1000,5000,20000,100000,300000 for all of it).
    # Ten seeds: a Hopper imitator either falls or hops, so rewards spread widely between seeds.
    diagnosis_sizes=(1000, 2000, 5000, 20000),
    diagnosis_seeds=10,
    # A greedy TRPO expert repeats one gait, its actions are an exact function of the state (held-out
    # MSE 1e-4), and neither imitator needs the previous action; sampled demonstrations cover the states
    # around that gait and give the thesis's regime (losses near 0.3) where the copycat shortcut pays.
    demonstrator="sampled",
    # Where the diagnosis on the seed-independent pools finds its widest gap (10 seeds, RESULTS.md), though
    # not above two standard errors; at 5,000 samples there is none (hence hopper's default is the thesis's protocol).
    n_demos=2000,
    # Policy execution by Thompson sampling from the linear model's posterior: on the planted bandit with
    # Hopper's measured returns (causalcore.search.bandits, bench/bench_policy_execution.py, 100 runs) its
    # answer after 50 episodes is acceptable in 19 runs against Algorithm 3's 12 (78 against 67 after 200),
    # worth 0.75 of the best graph's return against 0.64; neither reaches the 18 of 20. On real
    # episodes (bench/hopper_policy_execution.py, the networks of seeds 0 and 1, 5 searches each) the two were
    # alike: all three previous-action bits dropped in 3 of 10 answers against 1, reward 1651 against 1764.
    budget=StudyBudget(episodes=50, query_counts=(10, 20, 50, 100, 200, 500, 1000), mix_episodes=10, dagger_queries=8000, dagger_rounds=8,
                       policy_execution=PolicyExecutionConfig(sampler="thompson")),
    graph_bc=dict(steps=20000),
    discovery=DiscoveryConfig(variant="latent", hidden=256, batch_size=256, warmup_steps=5000, steps=15000),
    gail=GAILConfig(n_envs=4, n_steps=512, batch_size=64),  # PPO's MuJoCo settings: 2048-step rollouts, minibatches of 64
    gail_steps=1_000_000,
)
# Hopper under the thesis's protocol (frame skip 1, 2,000-step episodes, causalcore.envs.environments), the
# default: the greedy expert's own actions, as the copycat line of work records them. Over 10 seeds on the
# seed-independent pools (ccil diagnose --env hopper-fs1 --sizes 2000,4000,8000 --seeds 10 --eval-episodes 10)
# BC confounded fell more than two standard errors below BC original at every size; the intervention study
# takes 4,000 samples, where BC original came nearest the expert with the smallest spread (docs/protocols.md).
# Its searches were measured end to end with the thesis's Algorithm 3 (issue 16); the planted bandit behind
# Thompson sampling was calibrated on Hopper-v5's returns, so that lever stays with hopper-fs4 until measured here.
# Expert query asks only about states near the demonstrations, and pi_mix executes a random action at 30% of
# its steps: the greedy expert's demonstrations lie on one narrow gait, pi_mix leaves it within ~50 steps, and
# beyond a standardized distance of about 1 no graph's policy predicts the expert better than the empty
# graph's (bench/hopper_expert_query.py); the most disputed states are the farthest. 10 exploration episodes
# left 300-410 candidate states within that radius on seeds 0-3, short of 500 queries; 20 left at least 500.
# Its shared graph-conditional network stays on uniform graphs (graph_bc steps 20,000, hidden 256): no lever screened
# reached the target, acting with the true graph at 0.9 of BC original (bench/hopper_shared_levers.py, the study's
# pools, seeds 0-2, 10 evaluation episodes; held-out action MSE, true graph / all ones, the mean return, and in
# brackets the true graph's return over BC original's, the mean of the per-seed ratios):
#   plain BC (study rows):     original 1.2e-4, return 5844; confounded 8.9e-5, return 4994
#   uniform (study rows):      1.05e-3 / 5.7e-4, returns 1287 / 1346 (0.21 of BC original)
#   bernoulli, keep 0.9:       8.6e-4 / 6.4e-5, returns 1365 / 2157 (0.24)
#   bernoulli, keep 0.8:       6.4e-4 / 1.2e-4, returns 1712 / 1877 (0.29)
#   keep 0.8, 40,000 steps:    4.3e-4 / 1.0e-4, returns 984 / 1235 (seed 0 alone; 0.22 of its BC original)
# and with Adam's rate decayed by a cosine to 0 over the budget (BCConfig lr_schedule="cosine"; in braces the true
# graph's return over BC's original under the same schedule):
#   plain BC, cosine:          original 7.7e-5, return 6518; confounded 2.3e-5, return 5248
#   keep 0.8, cosine:          3.0e-4 / 3.8e-5, returns 2754 / 2704 (0.50: 0.72, 0.27, 0.50 by seed) {0.42}
#     over seeds 0-9:          3.2e-4 / 4.5e-5, returns 2068 / 2459 (0.35; uniform over the same seeds 0.20, 1214 / 972)
#   keep 0.9, cosine:          5.0e-4 / 2.9e-5, returns 2326 / 2909 (0.41) {0.36}
#   keep 0.7, cosine:          3.8e-4 / 8.5e-5, returns 1638 / 1171 (seed 0 alone; 0.36) {0.25}
#   keep 0.8, cosine, 40,000:  2.1e-4 / 3.3e-5, returns 2137 / 2482 (0.38: 0.56, 0.29, 0.31) {0.33}
#   keep 0.8, cosine, hidden 512: 2.7e-4 / 5.0e-5, returns 1588 / 1415 (seed 0 alone; 0.35) {0.24}
#   keep 0.8, cosine, the mean action of 3 networks (seeds s + 1000 i): 3.0e-4 / 4.4e-5, returns 2364 / 1813 (seed 0 alone; 0.52) {0.36}
# The schedule halves the true graph's error and raises its return 1.6x; plain BC gains on seed 0 (4547 to 6552) and
# holds on seeds 1-2. Both graphs' returns reach about half of their BC's. The true graph's error stays above BC
# original's, and lowering it further does not raise the return: twice the steps brought it to 2.1e-4 (1.6e-4 on seed
# 1, BC's 1.3e-4) and the return fell; on seed 0 three averaged networks or twice the width lowered it by a fifth
# to a quarter (averaging removes little: most of it is not seed noise), the return falling too.
# Keep 0.9 brings the all-ones graph's error to BC confounded's, not its return; more steps lower the true graph's
# error, not its return. Held-out error does not rank these imitators: the study's network of seed 0, fine-tuned on
# the true graph alone for 3,000 steps, reaches BC original's held-out MSE (1.43e-4 against 1.35e-4) and still falls
# within 608-922 steps where BC hops 1,190-1,509; on its own states its error is near BC's up to step 100 and 4-160x
# BC's at step 200, episode by episode (bench/hopper_on_policy_error.py, 5 episodes). The refit (causalcore.studies.refit) is what reaches BC on the chosen graph.
# What does reach BC is training on the very graph among a few (graphs="listed"; pools
# rebuilt on another machine, where plain BC original returned 4935 / 6498 / 6393 and confounded 4038 / 4340 / 4915
# on seeds 0-2; returns true graph / all ones, the mean of the per-seed ratios to BC original in brackets):
#   true graph and all ones (2 graphs, the bench's ones+truth): 5557 / 5826 (0.94: 0.98, 0.83, 1.01); over seeds 0-9
#     1.00, all ones 5588 against BC confounded 5262
#   the 8 subsets of the previous action, the state kept: 6226 / 5288 (1.07: 1.27, 0.95, 0.97)
#     over seeds 0-9: 5603 / 5316 (0.99, per seed 0.62-1.55; BC original 5880, confounded 5262)
#     each of its 8 graphs, 10 episodes (the previous-action bits kept): seed 0 000 6269, 001 5127, 010 6133, 011 5256,
#     100 5390, 101 6015, 110 6460, 111 5955; seed 1 6198, 5637, 6417, 6175, 5793, 5527, 6343, 5913; seed 2 6212, 5664,
#     4710, 4056, 5896, 5897, 4280, 3995: the true graph ranks 2nd, 3rd and 1st, within 220 of the best on each seed;
#     over seeds 0-9 it is the best of the 8 on 2 seeds (ranks 2, 3, 1, 5, 8, 4, 5, 4, 1, 5); the mean of each graph over
#     the 10 seeds is 5603 for the true graph, 5316 for all ones, 5375-5520 for the others: returns hardly tell them apart
#     (so policy execution could not name it); expert query over the 8 (bench/hopper_suspects.py: pi_mix over them, 30%
#     random actions, the support filter, the most disputed first) answered the true graph on 9 of 10 seeds after 50
#     labels (seed 0: 010) and on 10 of 10 after 100, 200 and 500, its loss on the 500 the lowest of the 8 on every seed. This search space assumes the previous action
#     is named as the suspect; over all 14 bits it is not built.
#   all ones, the true graph, the 14 single drops: 4936 / 4081 (0.84: 0.94, 0.69, 0.88)
#   keep 0.8, cosine, on the same pools:         1908 / 2878 (0.32)
# and in scratch runs on the same pools: 0-3 variables dropped (k uniform, then a uniform k-subset; the true graph is
# one of 364 three-drop graphs) 2702 / 1805 (0.45); 16 graphs over 4 coarse variables (the 11 state dimensions one
# bit, uniform) 1904 / 1773 (0.33). So a graph the network was not trained on among few, or a distribution that
# often drops most of the state, leaves it far below BC: a search must train the network on its own candidates.
# Trained so, the all-ones graph acts above BC confounded (mean 4431): with the previous action masked in half the
# draws the network does not copy it (dropout's fix), so returns alone separate the true graph from all ones little.
# "Study rows":
# the references, true-graph and dropout rows of a default `ccil intervene --env hopper` (the bench's --from-study).
# The search over the previous action's 8 subsets (suspects="previous-action": the network trains on them alone, the
# searches choose among them) is the default since `ccil intervene --env hopper --suspect previous-action --seeds 10`
# (20 evaluation episodes, under load). At 4,000 samples (2,270 s): BC original 5873.5, confounded 5271.9 (a paired gap
# of 602, s.e. 452: no confusion on this machine's pools), the true graph 5586.5 (0.95 of BC original, ratio of means),
# expert query on it on 10 of 10 seeds from 100 labels, policy execution on 1 of 10 after 50 episodes. At 8,000
# samples (2,525 s), the default since: BC original 6242.0, confounded 4306.1 (paired gap 1936, s.e. 579; the diagnosis
# there 1934 with s.e. 528, and 1521 with s.e. 534 on an earlier machine); the true graph 5694.6 (0.91 of BC original,
# ratio of means; 0.93 the mean of per-seed ratios 0.61-1.25), dropout 5251.3; expert query on the true graph on 9 of
# 10 seeds after 10 labels, on 10 of 10 from 20 to 1,000, its refit 6242.0 (BC original); policy execution 5798.6 after
# 50 episodes, the true graph on 2 of 10; DAgger 5603.6 after 1,382 labels, 6390.1 after 3,123 (the first past 95% of BC
# original's normalized score). Over every graph (suspects="all") the network acting with the true graph stayed at
# 0.2-0.4 of BC (above); its main-effects answer (bench/hopper_two_stage.py) is the lead there.
# Over the 8 subsets of the previous action, policy execution plays each candidate in turn (the cyclic design) and
# answers with the sparsest graph within one standard error, or 5% of the candidates' spread, of the best mean
# (causalcore.search.parsimony). Acting with a refit per candidate (bench/hopper_pe_refits.py, seeds 0-9, 50 episodes):
# all three previous-action bits dropped on 9 of 10 seeds (7 after 10 episodes), reward 6483.3 (s.e. 14.1), normalized
# 0.9969, against Algorithm 3's 5 of 10 and 6416.7 (s.e. 37.4); seed 0 keeps one bit, whose refit returns 6496 where the
# true graph's (BC original's) falls at 4083. On the same returns replayed (causalcore.search.bandits.MeasuredBandit, 100
# runs) it names the one-standard-error target 97 times, Algorithm 3 45, Thompson sampling 52. The default study
# (`ccil intervene --env hopper --seeds 10`, 3,817 s under load, networks and refits retrained) gave the same: refits 90%
# of seeds on the true graph after 20 and 50 episodes, 6483.3; through the shared network 60% after 50, 5764.0.
HOPPER_THESIS = replace(HOPPER_GYM, demonstrator="greedy", diagnosis_sizes=(2000, 4000, 8000), n_demos=8000, suspects="previous-action",
                        few_candidates=PolicyExecutionConfig(sampler="cyclic", answer="simplest"),
                        budget=replace(HOPPER_GYM.budget, policy_execution=None, mix_episodes=20,
                                       expert_query=ExpertQueryConfig(action_noise=0.3, support_radius=1.0)))
DEFAULTS: dict[str, EnvDefaults] = {
    "mountaincar": EnvDefaults(
        bc=BCConfig(steps=500),
        diagnosis_sizes=(300, 1000, 3000),
        n_demos=1000,
        budget=StudyBudget(episodes=20, query_counts=(5, 10, 20, 50, 100, 200, 500), mix_episodes=10, dagger_queries=5000, dagger_rounds=15),
        graph_bc=dict(steps=5000, hidden=128),
        # The categorical over 8 graphs. w = 100: the expert acts on (position, velocity) alone, so given
        # both the previous action adds no likelihood (conditional MI 0, Table 4.1) and the sparsity prior
        # removes it, while graphs that swap a cause for it lose likelihood. The sharper the tempered
        # posterior, the more q(G) sees this: over w = 1, 5, 20, 100, 200 (5 seeds each, `ccil intervene
        # --env mountaincar --prior disc --likelihood-weight W`) the true graph "110" held 0.11, 0.19, 0.35,
        # 0.66, 0.71 of the mass, and it was the mode on 0, 1, 5, 5, 5 seeds; w = 100 held on seeds 5-9 too.
        discovery=DiscoveryConfig(variant="categorical", hidden=128, warmup_steps=2000, steps=3000, likelihood_weight=100.0),
        gail_steps=200_000,
    ),
    # Each Hopper name has its protocol's defaults: the default protocol is chosen in causalcore.envs.environments alone.
    **{name: {"": HOPPER_GYM, "fs1-h2000": HOPPER_THESIS}[get_spec(name).protocol] for name in ("hopper", "hopper-fs4", "hopper-fs1")},
    **dict.fromkeys(ATARI_GAMES, ATARI),
}


def env_defaults(env: str) -> EnvDefaults:
    return DEFAULTS.get(env, GENERIC)


def bc_config(env: str, overrides: dict | None = None) -> BCConfig:
    """The environment's default BC configuration, with ``overrides`` applied."""
    return replace(env_defaults(env).bc, **(overrides or {}))


def discovery_config(env: str, overrides: dict | None = None) -> DiscoveryConfig:
    """The environment's default configuration of variational causal discovery, with ``overrides`` applied."""
    return replace(env_defaults(env).discovery, **(overrides or {}))


def gail_config(env: str, overrides: dict | None = None) -> GAILConfig:
    """The environment's default GAIL configuration, with ``overrides`` applied."""
    return replace(env_defaults(env).gail, **(overrides or {}))


def gail_steps(env: str) -> int:
    """GAIL's default budget of environment steps (``ccil intervene --method gail --budget``)."""
    return env_defaults(env).gail_steps


def diagnosis_defaults(env: str) -> dict:
    """The diagnosis sweep's dataset sizes and number of seeds for ``env`` (``ccil diagnose``)."""
    d = env_defaults(env)
    return dict(sizes=list(d.diagnosis_sizes), seeds=d.diagnosis_seeds)


def default_demonstrator(env: str) -> str:
    return env_defaults(get_spec(env).name).demonstrator


def default_suspects(env: str) -> str:
    """``ccil intervene --suspect``'s default: "all", or which variables the searches take as suspects."""
    return env_defaults(get_spec(env).name).suspects


def env_suspects(env: str, text: str | None = None, representation: str = "vae") -> tuple[int, ...] | None:
    """``--suspect`` ``text`` (default: the environment's) read against its confounded state: None for every
    graph, else the suspects' indices. Atari's variables are VAE latents, which hold no named suspect, or
    (``representation`` "objects") Pong's objects, named as ``causalcore.representation.objects.object_suspects`` reads them;
    over Pong's regions (score, digit) the search takes all four graphs."""
    text = text or default_suspects(env)
    spec = get_spec(env)
    if spec.state == "image":
        if representation == "objects":
            from causalcore.representation.objects import object_suspects

            return object_suspects(text)
        if representation == "regions" and text != "all":
            raise ValueError(f"{spec.name}: Pong's regions are two variables (score, digit), searched over all four graphs; use --suspect all")
        if text != "all":
            raise ValueError(f"{spec.name}: the variables over Atari frames are VAE latents, which hold no named suspect; use --suspect all")
        return None
    return parse_suspects(text, *state_dims(spec.name, "confounded"))


def study_defaults(env: str, budget: int | None = None, query_answer: str | None = None, suspects: str | None = None,
                   representation: str = "vae") -> dict:
    """The intervention study's defaults as the flow hands them to tasks; ``budget`` caps them (``StudyBudget.capped``);
    ``query_answer`` replaces expert query's answer rule (``ExpertQueryConfig.answer``; None: the environment's);
    ``suspects`` (``--suspect``; None: the environment's) decides whether policy execution runs as ``few_candidates`` says."""
    d = env_defaults(env)
    searched = d.budget if d.few_candidates is None else with_few_candidates(d, env_suspects(env, suspects, representation))
    out = dict(n_demos=d.n_demos, budget=with_query_answer(searched.capped(budget), query_answer), graph_bc=dict(d.graph_bc))
    if d.vae_frames is not None:
        out["vae"] = dict(n_frames=d.vae_frames, config=dict(d.vae))
    if d.region_bc:
        out["region_bc"] = dict(d.region_bc)
    return out


def with_few_candidates(d: EnvDefaults, suspects: tuple[int, ...] | None) -> StudyBudget:
    """``d.budget``, with policy execution as ``d.few_candidates`` says where the search is over so few candidates (the
    subsets of named ``suspects``) that each can be played several times."""
    if d.few_candidates is None or suspects is None or 2 ** len(suspects) > CYCLIC_MAX_GRAPHS:
        return d.budget
    return replace(d.budget, policy_execution=d.few_candidates)


def with_query_answer(budget: StudyBudget, answer: str | None) -> StudyBudget:
    """``budget`` with expert query answering by ``answer``; a config equal to the thesis's stays None, so that
    a study run with ``--query-answer argmin`` keeps the files (their names hash the budget) of one run without it."""
    if answer is None:
        return budget
    config = replace(budget.expert_query or ExpertQueryConfig(), answer=answer)
    return replace(budget, expert_query=None if config == ExpertQueryConfig() else config)


def answer_rule(budget: StudyBudget) -> str:
    """The rule by which expert query answers under ``budget`` (the rows' ``query_answer``)."""
    return (budget.expert_query or ExpertQueryConfig()).answer


def per_env_default(value: Callable[[EnvDefaults], object]) -> str:
    """How a flag's help states a per-environment default, read from these configs so that it cannot go
    stale: the environments whose value differs from the generic one, then "else" the generic value.

    ``per_env_default(lambda d: d.gail_steps)`` -> "hopper/hopper-fs4/hopper-fs1 1000000, else 200000".
    """

    def shown(v) -> str:
        return f"{v:g}" if isinstance(v, float) else ",".join(map(str, v)) if isinstance(v, tuple) else str(v)

    generic = value(GENERIC)
    by_value: dict[str, list[str]] = {}  # the environments that share a value, named together (hopper and its protocols)
    for env, d in DEFAULTS.items():
        if (v := value(d)) != generic:
            by_value.setdefault(shown(v), []).append(env)
    special = [f"{'/'.join(envs)} {v}" for v, envs in by_value.items()]
    return ", ".join([*special, f"else {shown(generic)}"]) if special else shown(generic)
