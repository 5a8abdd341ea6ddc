from __future__ import annotations

import numpy as np
import pytest

from keepaway_lite.lab import training
from keepaway_lite.lab.protocol import LearnParams

HOURS = 0.01  # 36 simulated seconds: a few episodes


def test_progress_reports_hours_throttled_and_at_the_end(monkeypatch):
    calls: list[float] = []
    base = training.learn("3v2", HOURS, 0, LearnParams())
    out = training.learn("3v2", HOURS, 0, LearnParams(), progress=calls.append)
    # a short run is far under one second between reports: only the final call
    assert calls == [pytest.approx(out.curve.hours)]
    np.testing.assert_array_equal(out.curve.duration_s, base.curve.duration_s)  # no stream touched
    monkeypatch.setattr(training, "PROGRESS_SECONDS", 0.0)  # no throttle: once per run of episodes, then the end
    calls.clear()
    out = training.learn("3v2", HOURS, 0, LearnParams(), progress=calls.append)
    done = np.cumsum(out.curve.duration_s) / 3600.0
    assert 1 < len(calls) <= len(out.curve) // 2  # runs of several episodes
    assert np.all(np.diff(calls) >= 0) and calls[-1] == pytest.approx(out.curve.hours)
    assert all(np.isclose(done, c).any() for c in calls)  # each after a whole episode
    monkeypatch.setattr(training, "RUN_EPISODES", 1)  # runs of one episode: a report after each
    calls.clear()
    out = training.learn("3v2", HOURS, 0, LearnParams(), progress=calls.append)
    assert len(calls) == len(out.curve) + 1
    np.testing.assert_allclose(calls[:-1], np.cumsum(out.curve.duration_s) / 3600.0)


@pytest.mark.parametrize("run", [1, 7])
def test_runs_of_any_length_give_the_same_trial(run, monkeypatch):
    """learn hands env.run_episodes RUN_EPISODES episodes at a time, cut short at each greedy
    checkpoint and at the end: runs of 1 or 7 give the curve, the checkpoints and the weights of 32."""
    base = training.learn("3v2", 0.1, 2, LearnParams(), eval_every_hours=0.03, eval_episodes=3)
    monkeypatch.setattr(training, "RUN_EPISODES", run)
    out = training.learn("3v2", 0.1, 2, LearnParams(), eval_every_hours=0.03, eval_episodes=3)
    np.testing.assert_array_equal(out.curve.duration_s, base.curve.duration_s)
    np.testing.assert_array_equal(out.checkpoints.hours, base.checkpoints.hours)
    np.testing.assert_array_equal(out.checkpoints.mean_s, base.checkpoints.mean_s)
    for a, b in zip(out.agents, base.agents):
        np.testing.assert_array_equal(a.learner.weights, b.learner.weights)


# ------------------------------------------------------------------ common random numbers


class _Perturbed:
    """A benchmark keeper that takes a uniformly random action with probability ``eps`` (own rng)."""

    def __init__(self, base, n_actions, rng, eps):
        self.base, self.n, self.rng, self.eps = base, n_actions, rng, eps

    def _act(self, state):
        return int(self.rng.integers(self.n)) if self.rng.random() < self.eps else self.base.act(state)

    def start(self, state):
        return self._act(state)

    def step(self, reward, state):
        return self._act(state)

    def end(self, reward, state=None):
        return None


def _team(cfg, arm, seed, eps):
    from keepaway_lite.keepaway.policies import make_team

    rng = np.random.default_rng([seed, arm])  # the keepers' stream: per arm
    return [_Perturbed(p, cfg.n_keepers, rng, eps) for p in make_team("pass-k2", cfg, rng)]


def _paired_jump_starts(crn: bool, eps_b: float, seeds: int = 20, episodes: int = 5) -> np.ndarray:
    """Per seed, (mean duration of arm b's first episodes) - (arm a's): a jump-start-like statistic.
    Arm a plays Pass K2, arm b Pass K2 with eps_b random actions. With ``crn`` both arms' episode k
    is reset from episode_seed(task, seed, k); without, each arm has its own environment stream."""
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv

    cfg = KeepawayConfig.for_task("3v2")
    env = KeepawayEnv(cfg)
    diffs = []
    for s in range(seeds):
        means = []
        for arm, eps in ((0, 0.0), (1, eps_b)):
            env_seed = s if crn else 1000 + 2 * s + arm  # independent streams: one per arm
            d = training.play_episodes(env, _team(cfg, arm, s, eps), "3v2", env_seed, episodes, "train")
            means.append(np.mean(d))
        diffs.append(means[1] - means[0])
    return np.array(diffs)


def test_common_random_numbers_cut_the_variance_of_paired_differences():
    # Identical policies: with CRN every paired difference is exactly 0; independent streams are not.
    same_crn = _paired_jump_starts(True, 0.0, seeds=6, episodes=4)
    same_ind = _paired_jump_starts(False, 0.0, seeds=6, episodes=4)
    assert np.all(same_crn == 0.0) and np.var(same_ind, ddof=1) > 0.01
    # Slightly different policies (2% random actions): the variance of the paired difference across
    # 20 seeds (5 episodes each) is below 0.35 of that with independent streams (measured 0.16). Two independent
    # sample variances of 20 with equal true variance fall below a ratio 0.35 with probability
    # ~1.3% (F(19, 19)), so this can fail if CRN buys nothing.
    crn = _paired_jump_starts(True, 0.02)
    ind = _paired_jump_starts(False, 0.02)
    assert np.var(crn, ddof=1) < 0.35 * np.var(ind, ddof=1)


def test_learn_resets_every_arm_from_the_same_episode_seeds(monkeypatch):
    """Episode k of every arm is reset from episode_seed(task, seed, k) (the seeds of the episodes
    each run of episodes played), so it starts from the same positions (a reset's only input)."""
    from keepaway_lite.keepaway.env import KeepawayEnv

    seen: list[int] = []
    original = KeepawayEnv.run_episodes

    def spy(self, agents, seeds, **kw):
        logs = original(self, agents, seeds, **kw)
        seen.extend(list(seeds)[:len(logs)])
        return logs

    monkeypatch.setattr(KeepawayEnv, "run_episodes", spy)
    runs = {}
    for arm in ("scratch", "reuse"):  # reuse with no library: all keepers learn, with the reuse arm's streams
        seen.clear()
        out = training.learn("4v3", HOURS, 3, LearnParams(), arm=arm)
        assert len(seen) == len(out.curve)
        runs[arm] = (list(seen), out.curve.duration_s)
    (seeds_a, dur_a), (seeds_b, dur_b) = runs["scratch"], runs["reuse"]
    n = min(len(seeds_a), len(seeds_b))
    assert n >= 3
    assert seeds_a[:n] == seeds_b[:n] == [training.episode_seed("4v3", 3, k) for k in range(n)]
    from keepaway_lite.keepaway.config import KeepawayConfig

    cfg = KeepawayConfig.for_task("4v3", 25)
    env_a, env_b = KeepawayEnv(cfg, seed=1), KeepawayEnv(cfg, seed=2)
    np.testing.assert_array_equal(env_a.reset(seed=seeds_a[2]).keepers, env_b.reset(seed=seeds_b[2]).keepers)
    assert not np.array_equal(dur_a[:n], dur_b[:n])  # the keepers' streams differ per arm


def test_episode_seeds_differ_by_episode_task_seed_and_stream():
    seeds = {training.episode_seed(t, s, k, st) for t in ("3v2", "4v3") for s in (0, 1)
             for k in range(50) for st in ("train", "eval")}
    assert len(seeds) == 2 * 2 * 50 * 2
    with pytest.raises(ValueError, match="episode must be in"):
        training.episode_seed("3v2", 0, -1)


# ------------------------------------------------------------------ greedy checkpoints


def test_same_seed_same_curve_and_checkpoints_leave_training_unchanged():
    a = training.learn("3v2", 0.03, 1, LearnParams())
    b = training.learn("3v2", 0.03, 1, LearnParams(), eval_every_hours=0.01, eval_episodes=3)
    c = training.learn("3v2", 0.03, 1, LearnParams(), eval_every_hours=0.01, eval_episodes=3)
    np.testing.assert_array_equal(a.curve.duration_s, b.curve.duration_s)  # bit for bit
    assert a.checkpoints is None
    ck = b.checkpoints
    np.testing.assert_array_equal(ck.mean_s, c.checkpoints.mean_s)
    assert len(ck) == 4  # 0, 0.01, 0.02, 0.03 h
    assert ck.hours[0] == 0.0 and np.all(np.diff(ck.hours) > 0)
    for i, h in enumerate(ck.hours):
        assert h >= 0.01 * i - 1e-9  # taken once training time has reached the multiple
        assert h in np.concatenate([[0.0], np.cumsum(b.curve.duration_s) / 3600.0])  # at an episode's end
    assert np.all(ck.n == 3) and np.all(ck.ci_low <= ck.mean_s) and np.all(ck.mean_s <= ck.ci_high)
    assert b.checkpoint_cycles > 0 and b.cycles == a.cycles  # checkpoint play is not training time


def test_first_checkpoint_is_the_untrained_greedy_team_on_shared_eval_states(tmp_path):
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.keepaway.policies import make_team

    src = training.learn("3v2", HOURS, 0, LearnParams())
    training.save_outcome(src, tmp_path / "3v2", "3v2", 0)
    kw = dict(eval_every_hours=HOURS, eval_episodes=4)
    scratch = training.learn("4v3", HOURS, 0, LearnParams(), arm="scratch", **kw)
    reuse = training.learn("4v3", HOURS, 0, LearnParams(), library_sources=[tmp_path / "3v2"], **kw)
    assert sum(hasattr(a, "history_arrays") for a in reuse.agents) == 3
    # at 0 h every weight is 0: greedy ties go to action 0 (hold) in both arms, and the two arms
    # play the same evaluation start states, so the first checkpoints agree exactly
    cfg = KeepawayConfig.for_task("4v3")
    hold = training.play_episodes(KeepawayEnv(cfg), make_team("hold", cfg), "4v3", 0, 4, "eval")
    assert scratch.checkpoints.mean_s[0] == pytest.approx(np.mean(hold), abs=1e-9)
    assert reuse.checkpoints.mean_s[0] == pytest.approx(np.mean(hold), abs=1e-9)


def test_learn_trial_writes_checkpoints_csv_and_reports_progress(tmp_path):
    from keepaway_lite.lab.curves import read_checkpoints_csv
    from keepaway_lite.lab.protocol import TrialSpec

    spec = TrialSpec("3v2", "scratch", 0, HOURS, eval_every_hours=HOURS / 2, eval_episodes=2)
    calls: list[float] = []
    summary = training.learn_trial(spec, tmp_path, {}, progress=calls.append)
    path = tmp_path / "checkpoints.csv"
    assert path.read_text().splitlines()[0] == "hours,mean_s,ci_low,ci_high,n"
    ck = read_checkpoints_csv(path)
    assert len(ck) == summary["checkpoints"] == 3 and list(ck.n) == [2, 2, 2]
    assert calls and calls[-1] == pytest.approx(summary["hours"])
    no_eval = training.learn_trial(TrialSpec("3v2", "scratch", 0, HOURS), tmp_path / "b", {})
    assert no_eval["checkpoints"] == 0 and not (tmp_path / "b" / "checkpoints.csv").exists()


def test_bad_checkpoint_arguments_name_the_parameter():
    with pytest.raises(ValueError, match=r"eval_every_hours must be in \[0, inf\), got -1"):
        training.learn("3v2", HOURS, 0, eval_every_hours=-1.0, eval_episodes=2)
    with pytest.raises(ValueError, match="eval_episodes must be an integer"):
        training.learn("3v2", HOURS, 0, eval_every_hours=1.0, eval_episodes=2.5)


# ------------------------------------------------------------------ the paper's arms stay as they were


def test_scratch_and_reuse_curves_are_the_ones_recorded_before_the_transfer_arms(tmp_path):
    # Recorded with the compiled engine of 0.4 (the transfer arms already there; before 0.4 the streams
    # were other ones): a change of any arm, or of the arms' order in ALL_ARMS, must not move a stream
    # of the paper's arms (the scratch arm is arm 0 and the reuse arm 1). Re-record only for a change
    # of the simulator or of the random streams, and say so in the commit.
    recorded = {
        "3v2-scratch": [6.0, 6.7, 6.2, 5.9, 3.4, 6.4, 2.9],
        "4v3-scratch": [4.0, 2.9, 5.6, 3.8, 4.3, 5.2, 4.7, 4.8, 5.4],
        "4v3-reuse": [3.6, 6.6, 3.3, 3.5, 4.3, 4.5, 4.1, 4.1, 5.0],
        "5v4-reuse": [4.0, 5.3, 4.7, 3.6, 2.8, 4.1, 5.1, 5.2, 3.9],
    }
    s = training.learn("3v2", HOURS, 0, LearnParams())
    training.save_outcome(s, tmp_path / "3v2", "3v2", 0)
    r = training.learn("4v3", HOURS, 0, LearnParams(), library_sources=[tmp_path / "3v2"], arm="reuse")
    training.save_outcome(r, tmp_path / "4v3", "4v3", 0)
    got = {
        "3v2-scratch": s.curve.duration_s,
        "4v3-scratch": training.learn("4v3", HOURS, 0, LearnParams(), arm="scratch").curve.duration_s,
        "4v3-reuse": r.curve.duration_s,
        "5v4-reuse": training.learn("5v4", HOURS, 0, LearnParams(), arm="reuse",
                                    library_sources=[tmp_path / "3v2", tmp_path / "4v3"]).curve.duration_s,
    }
    for key, durations in recorded.items():
        np.testing.assert_array_equal(got[key], durations, err_msg=key)


def test_paper_arms_identity_has_no_transfer_field():
    from keepaway_lite.lab.protocol import PROFILES, table5_trials
    from keepaway_lite.lab.provenance import trial_identity

    ident = {}
    for t in table5_trials(PROFILES["paper"], [0]):
        assert t.transfer is None
        ident[t.key] = trial_identity(t, {d: ident[d] for d in t.dependencies})
        assert sorted(ident[t.key]) == ["arm", "code", "eval_episodes", "eval_every_hours", "hours",
                                        "kit_version", "params", "reuses", "seed", "task", "trial"]
    assert list(training.trial_seed_sequence("4v3", "scratch", 0).entropy) == [0, 1, 0]
    assert list(training.trial_seed_sequence("4v3", "reuse", 2).entropy) == [2, 1, 1]  # [seed, task 4v3, arm reuse]


# ------------------------------------------------------------------ the transfer arms


@pytest.fixture(scope="module")
def source_3v2(tmp_path_factory):
    """A 3v2 team trained for HOURS, saved (keeper1..3)."""
    d = tmp_path_factory.mktemp("src") / "3v2"
    training.save_outcome(training.learn("3v2", 0.02, 0, LearnParams()), d, "3v2", 0)
    return d


def _capture_start(monkeypatch):
    """Spy on make_keepers: the agents as built (before any episode) and each learner's weights then."""
    seen = {}
    original = training.make_keepers

    def spy(*args, **kwargs):
        agents = original(*args, **kwargs)
        seen["agents"] = agents
        seen["weights"] = [np.array(a.learner.weights) for a in agents]
        return agents

    monkeypatch.setattr(training, "make_keepers", spy)
    return seen


def _mapped(source_dir, keeper, target):
    from keepaway_lite.value_transfer import keepaway_value_mapping
    from keepaway_lite.policy_files import keeper_policy_path, load_policy
    from keepaway_lite.value_transfer import compatible_tile_coder, map_weights

    pol = load_policy(keeper_policy_path(source_dir, keeper))
    chi = keepaway_value_mapping(pol.domain, target)
    return map_weights(pol.weights, pol.features, compatible_tile_coder(pol.features, chi), chi)


def test_value_arm_keepers_start_from_the_mapped_weights(source_3v2, monkeypatch):
    from keepaway_lite.reuse import LearningAgent

    seen = _capture_start(monkeypatch)
    out = training.learn("4v3", HOURS, 0, LearnParams(), library_sources=[source_3v2], arm="value")
    agents, start = seen["agents"], seen["weights"]
    assert [type(a) for a in agents] == [LearningAgent] * 4  # no library in the value arm
    for i in range(3):
        expected = _mapped(source_3v2, i + 1, out.env.domain)
        assert np.abs(expected).sum() > 0  # the source learned something
        np.testing.assert_array_equal(start[i], expected)
    assert not start[3].any()  # keeper 4 has no 3v2 policy: zero (no_source="zero")
    assert [p.name if p else None for p in out.value_sources] == ["keeper1", "keeper2", "keeper3", None]
    # the transferred keepers explore like the scratch arm by default: P(greedy) = 0 at episode 0
    assert all(a.strategy.schedule(0) == 0.0 for a in agents)
    assert not np.array_equal(agents[0].learner.weights, start[0])  # and then learn


def test_value_arm_epsilon_exploration_and_a_donor_for_the_keeper_without_source(source_3v2, monkeypatch):
    from keepaway_lite.lab.protocol import TransferParams

    seen = _capture_start(monkeypatch)
    tp = TransferParams(exploration="epsilon", no_source="copy", donor=2)
    training.learn("4v3", HOURS, 0, LearnParams(epsilon=0.05), library_sources=[source_3v2], arm="value", transfer=tp)
    np.testing.assert_array_equal(seen["weights"][3], seen["weights"][1])  # keeper 4 copies keeper 2
    # every keeper now starts from transferred weights: all on the fixed epsilon
    assert [a.strategy.schedule(k) for a in seen["agents"] for k in (0, 10**6)] == [0.95] * 8


def test_combined_arm_has_the_mapped_weights_and_the_library(source_3v2, monkeypatch):
    from keepaway_lite.reuse import LearningAgent, PRQAgent

    seen = _capture_start(monkeypatch)
    out = training.learn("4v3", HOURS, 0, LearnParams(), library_sources=[source_3v2], arm="combined")
    agents = seen["agents"]
    assert [type(a) for a in agents] == [PRQAgent] * 3 + [LearningAgent]
    for i in range(3):
        np.testing.assert_array_equal(seen["weights"][i], _mapped(source_3v2, i + 1, out.env.domain))
        assert [p.domain for p in agents[i].library] == [out.env.domain]  # one mapped 3v2 policy
        assert agents[i].names == ["new", "rho(keepaway 3v2 25x25)"]


def test_candidates_arm_libraries_hold_each_candidate_by_name(source_3v2, tmp_path):
    from keepaway_lite.lab.protocol import TransferParams
    from keepaway_lite.mapping import DEFAULT_CANDIDATES
    from keepaway_lite.reuse import LearningAgent, PRQAgent

    out = training.learn("4v3", HOURS, 0, LearnParams(), library_sources=[source_3v2], arm="candidates")
    assert [type(a) for a in out.agents] == [PRQAgent] * 3 + [LearningAgent]
    for a in out.agents[:3]:
        assert a.names == ["new"] + [f"rho[{k}](keepaway 3v2 25x25)" for k in DEFAULT_CANDIDATES]
    training.save_outcome(out, tmp_path / "4v3", "4v3", 0)
    names = np.load(tmp_path / "4v3" / "prq_keeper1.npz")["names"]
    assert list(names) == out.agents[0].names
    kinds = ("names", "all-to-last")
    out5 = training.learn("5v4", HOURS, 0, LearnParams(), library_sources=[source_3v2, tmp_path / "4v3"],
                          arm="candidates", transfer=TransferParams(candidates=kinds))
    assert out5.agents[0].names == ["new"] + [f"rho[{k}](keepaway {t} 25x25)" for t in ("3v2", "4v3") for k in kinds]
    assert out5.agents[3].names == ["new"] + [f"rho[{k}](keepaway 4v3 25x25)" for k in kinds]  # no 3v2 keeper 4
    assert isinstance(out5.agents[4], LearningAgent)


def test_gains_start_at_each_keepers_source_gain_counted_once(source_3v2, monkeypatch):
    """gain_start "source": keeper i's W of its 3v2 policy starts at keeper i's mean return when the
    3v2 team plays its greedy policies (a return is at most its episode's duration), with U = 1."""
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.keepaway.policies import PolicyAgent
    from keepaway_lite.policy_files import keeper_policy_path, load_policy

    built = {}
    original = training.make_keepers

    def spy(*args, **kwargs):
        agents = original(*args, **kwargs)
        built["start"] = [(a.w.copy(), a.counts.copy()) for a in agents if hasattr(a, "w")]
        return agents

    monkeypatch.setattr(training, "make_keepers", spy)
    out = training.learn("4v3", HOURS, 0, LearnParams(gain_start="source"), library_sources=[source_3v2])
    gains = training.source_gains(source_3v2, 0)
    assert out.source_gains == [gains] and len(gains) == 3
    for i, (w, counts) in enumerate(built["start"]):
        assert w.tolist() == [0.0, gains[i]] and counts.tolist() == [0, 1]
    team = [PolicyAgent(load_policy(keeper_policy_path(source_3v2, k))) for k in (1, 2, 3)]
    durations = training.play_episodes(KeepawayEnv(KeepawayConfig.for_task("3v2")), team, "3v2", 0,
                                       training.SOURCE_GAIN_EPISODES)
    assert 0 < min(gains) and max(gains) <= np.mean(durations) + 1e-9
    assert training.source_gains(source_3v2, 0) == gains  # the eval stream: the same every time


def test_the_readings_options_are_refused_with_a_sentence():
    with pytest.raises(ValueError, match="gain_start must be one of 'zero', 'source', got 'one'"):
        LearnParams(gain_start="one")
    with pytest.raises(ValueError, match="prq_choice must be one of 'keeper', 'team', got 'all'"):
        LearnParams(prq_choice="all")
    with pytest.raises(ValueError, match="prq_choice 'team' grows tau once per team episode: give tau_clock"):
        LearnParams(prq_choice="team", tau_clock="decision")
    with pytest.raises(ValueError, match="with prq_choice 'team' give gain_start 'zero'"):
        LearnParams(prq_choice="team", gain_start="source")


def test_a_team_choice_over_candidate_mappings_is_refused_with_a_sentence(source_3v2):
    with pytest.raises(ValueError, match="candidate mappings give several: use prq_choice 'keeper' with them"):
        training.learn("4v3", HOURS, 0, LearnParams(prq_choice="team"), library_sources=[source_3v2],
                       arm="candidates")
