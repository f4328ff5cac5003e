"""The evaluation harness: batched over a vector env, it scores exactly what one env at a time scores."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from maskdp_zoo import GoalGPT, MaskDP, preset
from maskdp_zoo.evaluation import RandomPolicy, run_sequential, run_suite, score
from maskdp_zoo.evaluation.report import markdown, write

WALKER = dict(obs_dim=24, action_dim=6, domain="walker")


def sequential(policy, kind, path, n, horizon=60):
    env = gym.make(f"maskdp/walker-walk-{kind}-v0", suite=path, **({"horizon": horizon} if kind == "prompt" else {}))
    return run_sequential(policy, env, range(n))


@pytest.mark.parametrize("kind", ["goal", "multigoal", "prompt"])
def test_vector_env_harness_equals_one_env_at_a_time(kind, suite_paths):
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", "tiny", **WALKER))
    path = suite_paths[("walker", "walk", kind)]
    run = run_suite(policy, "walker", "walk", kind, suite=path, num_envs=3, horizon=20, progress=False)
    assert run["num_envs"] == 3 and len(run["entries"]) == 8
    infos = sequential(policy, kind, path, 8, horizon=20)
    key = {"goal": "min_distance", "multigoal": "min_distances", "prompt": "return"}[kind]
    got = [e[key if kind != "multigoal" else "min_distances"] for e in run["entries"]]
    np.testing.assert_allclose(np.array(got, dtype=float), np.array([i[key] for i in infos], dtype=float), rtol=1e-4)
    s = score(kind, run["entries"])
    assert np.isfinite(s["distance" if kind != "prompt" else "return"])
    if kind == "prompt":
        assert "ratio" in s and s["reference_return"] == pytest.approx(np.mean([i["reference_return"] for i in infos]))


def test_harness_takes_act_only_and_callable_policies(suite_paths):
    path = suite_paths[("walker", "walk", "goal")]
    a = run_suite(RandomPolicy(6, seed=1), "walker", "walk", "goal", suite=path, num_envs=4, progress=False)
    b = run_suite(RandomPolicy(6, seed=1), "walker", "walk", "goal", suite=path, num_envs=4, progress=False)
    assert a["entries"] == b["entries"]  # same seed, same numbers
    zero = run_suite(
        lambda obs: np.zeros((len(obs["observation"]), 6), np.float32),
        "walker",
        "walk",
        "goal",
        suite=path,
        num_envs=2,
        progress=False,
    )
    assert len(zero["entries"]) == 8
    gpt = GoalGPT(preset("goal-gpt", "tiny", **WALKER))
    assert len(run_suite(gpt, "walker", "walk", "goal", suite=path, num_envs=5, progress=False)["entries"]) == 8


class Stateful:
    """A third-party policy with act() and reset(): acts on how many steps it has seen."""

    def __init__(self):
        self.seen, self.resets = 0, 0

    def reset(self):
        self.seen, self.resets = 0, self.resets + 1

    def act(self, obs):
        self.seen += 1
        shape = (len(obs["observation"]), 6) if np.ndim(obs["observation"]) == 2 else (6,)
        return np.full(shape, np.sin(self.seen), np.float32)


def test_an_act_only_policy_is_reset_at_each_episode_start(suite_paths):
    path = suite_paths[("walker", "walk", "goal")]
    policy = Stateful()
    run = run_suite(policy, "walker", "walk", "goal", suite=path, num_envs=1, limit=3, progress=False)
    env = gym.make("maskdp/walker-walk-goal-v0", suite=path)
    assert [e["min_distance"] for e in run["entries"]] == [
        i["min_distance"] for i in run_sequential(Stateful(), env, range(3))
    ]
    assert policy.resets == 4  # once before, once per episode start (the last, after the final entry, acts no more)
    with pytest.raises(ValueError, match=r"reset\(\) takes no env ids.*num_envs=1"):
        run_suite(Stateful(), "walker", "walk", "goal", suite=path, num_envs=2, limit=3, progress=False)


def test_seeds_are_distinct_their_order_does_not_matter_and_num_envs_is_recorded(suite_paths):
    from maskdp_zoo.evaluation import evaluate

    kw = dict(limit=2, num_envs=2, progress=False)
    a = evaluate(RandomPolicy(6, seed=0), "walker-stand", "goal", seeds=(0, 1), **kw)
    b = evaluate(RandomPolicy(6, seed=0), "walker-stand", "goal", seeds=(1, 0), **kw)
    assert a["seeds"] == b["seeds"] == [0, 1] and a["num_envs"] == 2
    with pytest.raises(ValueError, match="seeds must be distinct"):
        evaluate(RandomPolicy(6), "walker-stand", "goal", seeds=(0, 0), **kw)


def test_a_prompt_horizon_without_references_warns(suite_paths):
    from maskdp_zoo.evaluation import evaluate

    with pytest.warns(UserWarning, match="holds no expert reference at horizon 30"):
        out = evaluate(RandomPolicy(6), "walker-walk", "prompt", seeds=(0,), limit=1, horizon=30, progress=False)
    assert out["intervals"] is None


def test_start_and_limit_pick_a_slice_of_the_suite(suite_paths):
    path = suite_paths[("walker", "walk", "goal")]
    zero = lambda obs: np.zeros((len(obs["observation"]), 6), np.float32)  # noqa: E731
    full = run_suite(zero, "walker", "walk", "goal", suite=path, num_envs=3, progress=False)["entries"]
    part = run_suite(zero, "walker", "walk", "goal", suite=path, num_envs=3, progress=False, start=5, limit=2)[
        "entries"
    ]
    assert [e["min_distance"] for e in part] == [e["min_distance"] for e in full[5:7]]
    tail = run_suite(zero, "walker", "walk", "goal", suite=path, num_envs=3, progress=False, start=6, limit=50)[
        "entries"
    ]
    assert len(tail) == 2
    with pytest.raises(ValueError, match="start must index an entry"):
        run_suite(zero, "walker", "walk", "goal", suite=path, progress=False, start=8)


def test_evaluate_reads_the_suites_of_a_suite_dir(suite_paths, tmp_path):
    import shutil

    from maskdp_zoo.evaluation import evaluate

    zero = lambda obs: np.zeros((len(obs["observation"]), 6), np.float32)  # noqa: E731
    shutil.copy(suite_paths[("walker", "walk", "goal")], tmp_path / "walker-walk-goal-s3.npz")
    out = evaluate(zero, "walker-walk", "goal", seeds=(3,), num_envs=4, progress=False, suite_dir=tmp_path)
    direct = run_suite(zero, "walker", "walk", "goal", suite=suite_paths[("walker", "walk", "goal")], progress=False)
    assert out["per_seed"][3]["episodes"] == 8
    assert out["per_seed"][3]["distance"] == pytest.approx(score("goal", direct["entries"])["distance"])
    with pytest.raises(ValueError, match=r"no suite walker-walk-goal-s0.npz in suite_dir .*walker-walk-goal-s3"):
        evaluate(zero, "walker-walk", "goal", seeds=(0,), progress=False, suite_dir=tmp_path)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(task="walker"), "unknown task ''"),
        (dict(task="walker-fly"), "unknown task 'fly'"),
        (dict(kind="goals"), "unknown suite kind 'goals'"),
        (dict(limit=0), "limit must be None"),
        (dict(num_envs=0), "num_envs must be an integer >= 1"),
        (dict(horizon=2.5), "horizon must be an integer"),
        (dict(start=-1), "start must be an integer >= 0"),
        (dict(seeds=()), "seeds must be one or more integers"),
        (dict(seeds=(0, -1)), "seeds must be one or more integers"),
    ],
)
def test_evaluate_names_a_bad_argument_before_running(kwargs, message):
    from maskdp_zoo.evaluation import evaluate

    args = {"task": "walker-walk", "kind": "goal", **kwargs}
    with pytest.raises(ValueError, match=message):
        evaluate(RandomPolicy(6), args.pop("task"), args.pop("kind"), progress=False, **args)


def test_harness_refuses_a_checkpoint_from_another_domain(suite_paths):
    policy = MaskDP(preset("maskdp", "tiny", **WALKER))
    with pytest.raises(ValueError, match="trained on walker"):
        run_suite(policy, "cheetah", "run", "goal", suite=suite_paths[("cheetah", "run", "goal")], progress=False)


def test_report_writes_json_and_markdown(tmp_path):
    results = [
        {
            "task": "walker-walk",
            "kind": "goal",
            "method": "m",
            "seeds": [0, 1],
            "limit": None,
            "horizon": None,
            "summary": {"distance": {"mean": 1.234, "std": 0.1}},
        },
        {
            "task": "walker-walk",
            "kind": "prompt",
            "method": "m",
            "seeds": [0, 1],
            "limit": 5,
            "horizon": 20,
            "summary": {
                "return": {"mean": 10.0, "std": 1.0},
                "reference_return": {"mean": 12.0, "std": 0.0},
                "ratio": {"mean": 0.83, "std": 0.01},
            },
        },
    ]
    js, md = write(results, tmp_path)
    assert json.loads(js.read_text()) == results
    text = md.read_text()
    assert (
        "| walker-walk | m | 1.23 ± 0.10 |" in text
        and "| walker-walk | m | 20 | 10.0 ± 1.0 | 12.0 ± 0.0 | 0.83 ± 0.01 |" in text
    )
    assert text == markdown(results)


def _goal_rows(kind, task, distances):
    per_goal = lambda d: {"per_goal": {"mean": [d] * 5, "std": [0.0] * 5}} if kind == "multigoal" else {}  # noqa: E731
    return [
        {
            "task": task,
            "kind": kind,
            "method": m,
            "seeds": [0],
            "limit": None,
            "horizon": None,
            "summary": {"distance": {"mean": d, "std": 0.0}, **per_goal(d)},
        }
        for m, d in distances.items()
    ]


def test_comparison_tables_bold_the_best_learned_method_and_check_the_targets():
    results = (
        _goal_rows("goal", "walker-walk", {"MaskDP (closed)": 1.0, "Goal-MLP": 2.0, "Goal-GPT": 3.0, "random": 0.1})
        + _goal_rows("goal", "walker-run", {"MaskDP (closed)": 4.0, "Goal-MLP": 2.0, "Goal-GPT": 3.0, "random": 9.0})
        # multi goal is judged per domain, on the mean over its tasks: (1 + 4) / 2 > (2 + 2) / 2
        + _goal_rows("multigoal", "walker-walk", {"MaskDP (closed)": 1.0, "Goal-MLP": 2.0, "Goal-GPT": 3.0})
        + _goal_rows("multigoal", "walker-run", {"MaskDP (closed)": 4.0, "Goal-MLP": 2.0, "Goal-GPT": 3.0})
    )
    text = markdown(results)
    assert "| walker-walk | **1.00 ± 0.00** | 2.00 ± 0.00 | 3.00 ± 0.00 | 0.10 ± 0.00 |" in text  # random never bold
    assert "| walker-run | 4.00 ± 0.00 | **2.00 ± 0.00** | 3.00 ± 0.00 | 9.00 ± 0.00 |" in text
    assert (
        "single-goal: MaskDP (closed)'s mean over suite seeds is below both Goal-MLP's and Goal-GPT's "
        "in 1 of 2 tasks: walker-walk" in text
    )
    assert (
        "multi-goal: MaskDP (closed)'s mean over suite seeds is below both Goal-MLP's and Goal-GPT's "
        "in 0 of 1 domains (target" in text
    )
    assert "walker, mean over its tasks: MaskDP (closed) 2.500, Goal-MLP 2.000, Goal-GPT 3.000" in text
    assert "skill prompting" not in text  # no prompt results, no prompt target line


def test_iqm_and_stratified_bootstrap_intervals():
    from maskdp_zoo.evaluation.stats import bootstrap_ci, interval_summary, iqm

    assert iqm([1, 2, 3, 4, 5, 6, 7, 100]) == 4.5  # the middle half: 3, 4, 5, 6
    assert iqm([7.0]) == 7.0
    rng = np.random.default_rng(1)
    strata = [rng.normal(5.0, 1.0, 100), rng.normal(6.0, 1.0, 100)]
    summary = interval_summary(strata)
    assert summary == interval_summary(strata)  # a seeded bootstrap: the same scores, the same interval
    for key in ("iqm", "mean"):
        low, high = summary[key]["ci95"]
        assert low < summary[key]["value"] < high and high - low < 0.6
    assert summary["scores"] == 200
    # Stratified: a stratum's size never changes, so a constant stratum contributes exactly.
    assert bootstrap_ci([np.zeros(3), np.ones(1)], np.mean, reps=50) == (0.25, 0.25)
    with pytest.raises(ValueError, match="at least one score"):
        bootstrap_ci([np.zeros(3), np.array([])], np.mean)


def test_probability_of_improvement_is_mann_whitney_per_stratum():
    from maskdp_zoo.evaluation.stats import improvement_ci, probability_of_improvement

    # task 1: every x beats every y (1.0); task 2: no pair wins and one of the four ties (0.125)
    x, y = [np.array([3.0, 4.0]), np.array([1.0, 2.0])], [np.array([1.0, 2.0]), np.array([2.0, 5.0])]
    assert probability_of_improvement(x, y) == pytest.approx((1.0 + 0.125) / 2)
    assert probability_of_improvement(y, x) == pytest.approx(1.0 - (1.0 + 0.125) / 2)  # the two sides sum to 1
    assert probability_of_improvement(x, x) == 0.5
    low, high = improvement_ci(x, y, reps=200)
    assert (low, high) == improvement_ci(x, y, reps=200)  # seeded
    assert 0.0 <= low <= probability_of_improvement(x, y) <= high <= 1.0 and low < high
    with pytest.raises(ValueError, match="same, non-zero number of strata"):
        probability_of_improvement(x, y[:1])
    with pytest.raises(ValueError, match="at least one score on each side"):
        probability_of_improvement([np.array([])], [np.array([1.0])])


def _scored(task, method, seeds_scores, kind="goal"):
    """A result as `evaluate` returns it, from per-seed entry scores."""
    from maskdp_zoo.evaluation.stats import interval_summary

    strata = [np.asarray(s, float) for s in seeds_scores]
    means = [s.mean() for s in strata]
    key = "distance" if kind != "prompt" else "ratio"
    return {
        "task": task,
        "kind": kind,
        "method": method,
        "seeds": list(range(len(strata))),
        "limit": None,
        "horizon": 60 if kind == "prompt" else None,
        "summary": {key: {"mean": float(np.mean(means)), "std": float(np.std(means))}},
        "intervals": interval_summary(strata),
        "entry_scores": {str(i): s.tolist() for i, s in enumerate(strata)},
    }


def test_tables_lead_with_iqm_intervals_and_call_wins_only_where_intervals_do_not_overlap(tmp_path):
    from maskdp_zoo.evaluation.plots import all_charts
    from maskdp_zoo.evaluation.report import call

    rng = np.random.default_rng(0)
    close = lambda c: [rng.normal(c, 0.5, 50), rng.normal(c, 0.5, 50)]  # noqa: E731
    results = [
        _scored("walker-walk", "MaskDP (closed)", close(1.0)),
        _scored("walker-walk", "Goal-MLP", close(3.0)),  # far: a call
        _scored("walker-walk", "Goal-GPT", close(1.05)),  # near: overlapping intervals
    ]
    text = markdown(results)
    iv = results[0]["intervals"]["iqm"]
    assert f"{iv['value']:.2f} [{iv['ci95'][0]:.2f}, {iv['ci95'][1]:.2f}]" in text
    assert "single-goal min L2 distance, walker-walk: MaskDP (closed) better than Goal-MLP; overlaps Goal-GPT." in text
    assert "mean ± std over seeds" in text  # 2 seeds: the secondary column is there
    assert call(results[1], results[0], lower_is_better=True) == "worse"
    one_seed = [
        _scored("walker-walk", m, [rng.normal(c, 0.5, 30)]) for m, c in (("MaskDP (closed)", 1), ("Goal-MLP", 2))
    ]
    text = markdown(one_seed)
    assert "± 0.00" not in text.split("### Details")[0] and "mean ± std over seeds" not in text
    made = {p.name for p in all_charts(results, tmp_path)}
    assert {"single_goal.png", "single_goal_intervals.png", "single_goal_profile.png"} <= made


def test_prompt_ratios_leave_out_entries_where_the_expert_earned_nothing():
    from maskdp_zoo.evaluation.harness import MIN_REFERENCE_PER_STEP, entry_scores

    h = 20
    entries = [
        {"return": 10.0, "reference_return": 12.5, "horizon": h},
        {"return": 0.5, "reference_return": 1e-127, "horizon": h},  # an expert that never neared the target
        {"return": 1.0, "reference_return": MIN_REFERENCE_PER_STEP * h, "horizon": h},  # at the floor: kept
    ]
    np.testing.assert_allclose(entry_scores("prompt", entries), [0.8, 1.0 / (MIN_REFERENCE_PER_STEP * h)])
    assert entry_scores("prompt", entries[1:2]) is None  # no entry with a defined ratio
    zero = {"return": 0.0, "reference_return": 0.0, "horizon": h}  # left out like 1e-127, not the whole seed
    np.testing.assert_allclose(entry_scores("prompt", [*entries, zero]), entry_scores("prompt", entries))
    assert entry_scores("prompt", [{"return": 1.0, "horizon": h}]) is None  # the suite holds no reference
    # the seed summary stays the ratio of means over every entry
    assert score("prompt", entries)["ratio"] == pytest.approx(np.mean([10.0, 0.5, 1.0]) / np.mean([12.5, 1e-127, 0.02]))


class NeedsIds(Stateful):
    """reset(env_ids) with no default: reset only through ids, never with none."""

    def reset(self, env_ids):
        self.seen, self.resets = 0, self.resets + 1


class CallableStateful:
    """The same policy as a callable with reset(), and no act()."""

    def __init__(self):
        self.inner = Stateful()
        self.reset = self.inner.reset

    def __call__(self, obs):
        return self.inner.act(obs)


def test_a_callable_with_reset_and_a_reset_that_needs_env_ids_are_reset_at_each_episode(suite_paths):
    path = suite_paths[("walker", "walk", "goal")]
    env = gym.make("maskdp/walker-walk-goal-v0", suite=path)
    reference = [i["min_distance"] for i in run_sequential(Stateful(), env, range(3))]
    for policy in (NeedsIds(), CallableStateful()):
        run = run_suite(policy, "walker", "walk", "goal", suite=path, num_envs=1, limit=3, progress=False)
        assert [e["min_distance"] for e in run["entries"]] == reference, type(policy).__name__


def _returns(value):
    return lambda obs: value(len(obs["observation"]))


@pytest.mark.parametrize(
    "policy, message",
    [
        (_returns(lambda n: np.zeros(6, np.float32)), r"got shape \(6,\); expected one row per env, shape \(2, 6\)"),
        (_returns(lambda n: np.zeros(n * 6, np.float32)), r"got shape \(12,\)"),
        (_returns(lambda n: np.zeros((n - 1, 6), np.float32)), r"got shape \(1, 6\)"),
        (_returns(lambda n: np.zeros((n + 3, 6), np.float32)), r"got shape \(5, 6\)"),
        (_returns(lambda n: (np.zeros((n, 6), np.float32), None)), r"got a tuple of 2; .*act and callables return"),
        (_returns(lambda n: None), "got None; expected one row per env"),
        (_returns(lambda n: np.full((n, 6), "0.1")), "got dtype <U3; they must be numbers"),
        (_returns(lambda n: np.zeros((n, 6), bool)), "got dtype bool"),
        (_returns(lambda n: np.zeros((n, 6), complex)), "got dtype complex128"),
    ],
    ids=["one-action", "flat", "too-few", "too-many", "tuple", "none", "strings", "bools", "complex"],
)
def test_actions_the_harness_cannot_use_are_refused_with_what_it_expects(policy, message, suite_paths):
    path = suite_paths[("walker", "walk", "goal")]
    with pytest.raises(ValueError, match=message):
        run_suite(policy, "walker", "walk", "goal", suite=path, num_envs=2, limit=2, progress=False)


def test_a_predict_that_returns_the_actions_alone_is_refused():
    class Bare:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.zeros((len(obs["observation"]), 6), np.float32)

    with pytest.raises(ValueError, match=r"Bare.predict returned ndarray; expected \(actions, state\)"):
        run_suite(Bare(), "walker", "walk", "goal", num_envs=2, limit=2, progress=False)


def test_reports_of_your_own_results_name_what_they_need_and_label_what_they_show(suite_paths):
    from maskdp_zoo.evaluation import evaluate
    from maskdp_zoo.evaluation.report import call, comparison

    kw = dict(seeds=(0,), limit=2, num_envs=2, progress=False)
    with pytest.warns(UserWarning, match="no expert reference at horizon 30"):
        short = evaluate(RandomPolicy(6), "walker-walk", "prompt", horizon=30, **kw)
    full = evaluate(RandomPolicy(6), "walker-walk", "prompt", horizon=60, **kw)
    with pytest.raises(ValueError, match=r"result\(s\) \[0, 1\] have no 'method' name"):
        markdown([short, full])
    short["method"], full["method"] = "mine", "mine"
    foot = comparison([short, full]).strip().splitlines()[-1]
    assert foot.startswith("IQM [95% stratified-bootstrap interval]") and "1 result(s) without this score" in foot
    with pytest.raises(ValueError, match="mine on walker-walk prompt has no intervals to compare"):
        call(short, full, lower_is_better=False)
    from maskdp_zoo.evaluation.stats import iqm

    x = np.random.default_rng(0).normal(size=7)
    assert iqm(x) == pytest.approx(np.sort(x)[1:6].mean())  # floor(7 / 4) = 1 cut from each end


def test_a_reset_with_keyword_options_only_is_called_without_ids_and_tensors_and_lists_are_taken(suite_paths):
    import torch

    path = suite_paths[("walker", "walk", "goal")]
    zeros = lambda obs: np.zeros((len(obs["observation"]), 6), np.float32)  # noqa: E731
    reference = run_suite(zeros, "walker", "walk", "goal", suite=path, num_envs=1, limit=2, progress=False)

    class KeywordReset:
        def __init__(self):
            self.resets = 0

        def __call__(self, obs):
            return torch.zeros(len(obs["observation"]), 6, requires_grad=True)  # a tensor that needs grad

        def reset(self, *, seed=None):
            self.resets += 1

    class ListPredict:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return [zeros(obs).tolist(), None]

    policy = KeywordReset()
    for p in (policy, ListPredict()):
        run = run_suite(p, "walker", "walk", "goal", suite=path, num_envs=1, limit=2, progress=False)
        assert run["entries"] == reference["entries"], type(p).__name__
    assert policy.resets == 3  # before, and at each episode start (reset(), not reset(ids))
    with pytest.raises(ValueError, match=r"reset\(\) takes no env ids"):
        run_suite(KeywordReset(), "walker", "walk", "goal", suite=path, num_envs=2, limit=2, progress=False)


def test_a_comparison_with_no_scored_cells_prints_no_table(suite_paths):
    from maskdp_zoo.evaluation import evaluate
    from maskdp_zoo.evaluation.report import comparison

    with pytest.warns(UserWarning, match="no expert reference"):
        short = evaluate(RandomPolicy(6), "walker-walk", "prompt", seeds=(0,), limit=1, horizon=30, progress=False)
    short["method"] = "mine"
    assert comparison([short]) == ""
