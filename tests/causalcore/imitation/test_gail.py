"""GAIL: its config, its discriminator on a planted problem, and a tiny run end to end."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from causalcore.data.demonstrations import Demonstrations
from causalcore.imitation.gail import GAIL, checkpoint_steps, expert_pairs, gail_rows
from causalcore.imitation.gail_config import GAILConfig
from causalcore.imitation.gail_discriminator import (
    Discriminator,
    PairEncoder,
    discriminator_loss,
    reward_from_logits,
)
from causalcore.studies.interventions import StudyContext

pytestmark = pytest.mark.usefixtures("one_torch_thread")


TINY = GAILConfig(n_envs=2, n_steps=64, batch_size=64, n_epochs=2, disc_updates=2, disc_batch_size=64)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_envs=0), "n_envs must be a positive integer"),
        (dict(reward="wasserstein"), "reward must be one of"),
        (dict(gamma=1.0), "0 < gamma < 1"),
        (dict(grad_penalty=-1.0), "grad_penalty must be non-negative"),
        (dict(n_envs=1, n_steps=32, batch_size=64), "exceeds a rollout"),
    ],
)
def test_config_says_what_it_expected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GAILConfig(**kwargs)


def test_checkpoints_of_a_budget():
    assert checkpoint_steps(1000, 4) == [0, 250, 500, 750, 1000]
    with pytest.raises(ValueError, match="must be positive"):
        checkpoint_steps(0, 4)


def test_rewards_from_logits():
    logits = torch.tensor([-2.0, 0.0, 30.0])
    np.testing.assert_allclose(reward_from_logits(logits, "logit", 10.0), [-2.0, 0.0, 10.0])
    np.testing.assert_allclose(reward_from_logits(logits, "gail", 10.0), [np.log1p(np.exp(-2.0)), np.log(2.0), 10.0], rtol=1e-6)


def _train(encoder, expert_x, random_x, seed=0, steps=300):
    config = GAILConfig()  # the defaults: gradient penalty and entropy bonus on
    gen = torch.Generator().manual_seed(seed)
    disc = Discriminator(expert_x.shape[1], 64, 2, gen)
    opt = torch.optim.Adam(disc.parameters(), lr=config.disc_learning_rate)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        loss, _ = discriminator_loss(disc, expert_x[rng.integers(0, len(expert_x), 128)], random_x[rng.integers(0, len(random_x), 128)], config, gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return disc


def test_discriminator_separates_expert_from_random_continuous_actions():
    # Planted: the expert's action is the sign of the first feature, the other's uniform in [-1, 1].
    # A smooth D (the gradient penalty) blurs the random actions next to the expert's, so they are
    # scored apart: accuracy over all pairs, and over the random pairs at least 0.5 away.
    rng = np.random.default_rng(0)
    space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    x = rng.normal(size=(4000, 3)).astype(np.float32)
    expert_a, random_a = np.sign(x[:, :1]), rng.uniform(-1, 1, size=(4000, 1)).astype(np.float32)
    enc = PairEncoder.fit(x[:2000], space)
    disc = _train(enc, enc.encode(x[:2000], expert_a[:2000]), enc.encode(x[:2000], random_a[:2000]))
    test = slice(2000, None)
    far = np.abs(random_a[test, 0] - expert_a[test, 0]) > 0.5
    with torch.no_grad():
        on_expert = (disc(enc.encode(x[test], expert_a[test])) > 0).float().mean()
        on_random = disc(enc.encode(x[test], random_a[test])) < 0
    assert (on_expert + on_random.float().mean()) / 2 > 0.85, (on_expert, on_random.float().mean())
    assert (on_expert + on_random[torch.from_numpy(far)].float().mean()) / 2 > 0.95


def test_discriminator_separates_expert_from_random_discrete_actions():
    # A uniform action agrees with the expert half the time; those pairs are indistinguishable,
    # so accuracy is scored on expert pairs against the random pairs that disagree.
    rng = np.random.default_rng(1)
    space = gym.spaces.Discrete(2)
    x = rng.normal(size=(4000, 3)).astype(np.float32)
    expert_a, random_a = (x[:, 0] > 0).astype(np.int64), rng.integers(0, 2, size=4000)
    enc = PairEncoder.fit(x[:2000], space)
    disc = _train(enc, enc.encode(x[:2000], expert_a[:2000]), enc.encode(x[:2000], random_a[:2000]))
    test = slice(2000, None)
    with torch.no_grad():
        on_expert = (disc(enc.encode(x[test], expert_a[test])) > 0).float().mean()
        on_wrong = (disc(enc.encode(x[test], 1 - expert_a[test])) < 0).float().mean()
    assert (on_expert + on_wrong) / 2 > 0.9, (on_expert, on_wrong)


def test_the_absorbing_state_sits_far_from_every_pair():
    enc = PairEncoder.fit(np.random.default_rng(0).normal(size=(100, 2)).astype(np.float32), gym.spaces.Discrete(3), 10.0)
    pairs, absorbing = enc.encode(np.zeros((1, 2)), [1]), enc.absorbing(2, 1)
    assert pairs.shape == (1, 6)  # 2 standardized state variables, 3 one-hot actions, the flag
    assert absorbing.shape == (2, 6) and (absorbing[:, :-1] == 0).all() and (absorbing[:, -1] == 10.0).all()
    assert pairs[0, -1] == 0.0


def test_absorbing_counts_only_finished_short_episodes():
    lengths = [5, 10, 3]  # time limit 10: the first terminated, the second ran out of time, the last may be cut
    episode = np.concatenate([np.full(n, i) for i, n in enumerate(lengths)])
    n = len(episode)
    demos = Demonstrations(
        episode=episode, step=np.concatenate([np.arange(k) for k in lengths]), obs=np.zeros((n, 2), np.float32),
        prev_action=np.ones((n, 1), np.float32), action=np.zeros(n, np.int64), reward=np.zeros(n, np.float32),
    )
    states, actions, n_terminated = expert_pairs(demos, "confounded", 10)
    assert states.shape == (n, 3) and n_terminated == 1


@pytest.fixture(scope="module")
def mountaincar_demos():
    from causalcore.data.collection import collect_demos
    from causalcore.data.experts import load_expert
    from causalcore.data.paths import experts_dir

    expert = load_expert("mountaincar", experts_dir())
    return collect_demos("mountaincar", expert.act, 300, seed=0)


def test_tiny_gail_rows_end_to_end(mountaincar_demos):
    ctx = StudyContext(env="mountaincar", seed=0, n_demos=len(mountaincar_demos), n_eval_episodes=2)
    rows = gail_rows(ctx, mountaincar_demos, 512, config=TINY, n_checkpoints=2)
    assert [r["method"] for r in rows] == ["gail-original"] * 3 + ["gail-confounded"] * 3
    for setting in ("original", "confounded"):
        part = [r for r in rows if r["method"] == f"gail-{setting}"]
        assert [r["n_steps"] for r in part] == [0, 256, 512]
        assert [r["n_episodes"] for r in part] == [0, 0, 2]  # two environments, 200-step episodes
        assert all(r["n_queries"] == 0 and r["graph"] == "" and r["graph_hamming"] == -1 and r["prior"] == "none" for r in part)
        assert all(-200.0 <= r["reward"] <= 0.0 for r in part)


def test_same_seed_same_numbers_even_interleaved(mountaincar_demos):
    # Two runs taking turns in one process (as under a thread task runner) must not share
    # SB3's global generators: each equals a run on its own.
    alone = GAIL("mountaincar", "confounded", mountaincar_demos, config=TINY, seed=3)
    alone.learn(256)
    a, b = (GAIL("mountaincar", "confounded", mountaincar_demos, config=TINY, seed=s) for s in (3, 4))
    for _ in range(2):
        a.learn(128)
        b.learn(128)
    assert a.n_steps == alone.n_steps == 256 and a.metrics == alone.metrics and a.metrics != b.metrics
    obs = np.random.default_rng(0).uniform(-1, 0.5, size=(20, 3)).astype(np.float32)
    np.testing.assert_array_equal(a.act(obs), alone.act(obs))
    for g in (alone, a, b):
        g.close()
