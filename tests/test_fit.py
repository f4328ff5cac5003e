"""`fit`: learning, determinism, exact resume, DDP equivalence, pickle-free checkpoints."""

from __future__ import annotations

import csv
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors import safe_open
from safetensors.torch import load_file

from maskdp_zoo.models.configs import TrainConfig, preset
from maskdp_zoo.models.layers import SelfAttention
from maskdp_zoo.policies import POLICY_CLASSES, MaskDP
from maskdp_zoo.training import fit, read_training_state

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "train_ddp.py"
FAST = dict(batch_size=16, lr=1e-3, progress=False)


pytestmark = pytest.mark.usefixtures("one_thread")


def make_policy(seed=0):
    torch.manual_seed(seed)
    return MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker"))  # context 16


def weights(policy):
    return {k: v.detach().clone() for k, v in policy.state_dict().items()}


def log_rows(run_dir):
    with open(Path(run_dir) / "log.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_loss_decreases_and_saves_final(dataset, tmp_path):
    policy = make_policy()
    out = fit(policy, dataset, steps=200, log_every=5, checkpoint_every=100, run_dir=tmp_path, snapshot_at=[50], **FAST)
    losses = [row["loss"] for row in out["history"]]
    assert len(losses) == 40 and out["step"] == 200
    first, last = np.mean(losses[:10]), np.mean(losses[-10:])
    assert last < 0.85 * first, f"loss did not go down: first 10 logs {first:.3f}, last 10 {last:.3f}"
    assert not torch.all(policy.state_std == 1), "fit should set the normalisation from the dataset"
    np.testing.assert_allclose(policy.state_mean.numpy(), dataset.state_stats().mean, rtol=1e-6)
    rows = log_rows(tmp_path)
    assert list(rows[0]) == ["step", "loss", "action_loss", "state_loss", "lr", "wall_time_s"]
    assert [float(r["loss"]) for r in rows] == pytest.approx(losses)
    reloaded = MaskDP.from_pretrained(tmp_path / "final")
    for k, v in policy.state_dict().items():
        assert torch.equal(reloaded.state_dict()[k], v), k
    assert sorted(p.name for p in (tmp_path / "snapshots").iterdir()) == ["step-000000050", "step-000000200"]
    early = MaskDP.from_pretrained(tmp_path / "snapshots" / "step-000000050")
    assert any(not torch.equal(early.state_dict()[k], v) for k, v in policy.state_dict().items())


def test_same_seed_same_weights(dataset):
    runs = {}
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        policy = make_policy()
        fit(policy, dataset, steps=25, seed=seed, log_every=5, **FAST)
        runs[name] = weights(policy)
    assert all(torch.equal(runs["a"][k], runs["b"][k]) for k in runs["a"])
    assert not all(torch.equal(runs["a"][k], runs["c"][k]) for k in runs["a"])


def test_fused_adam_matches_the_per_tensor_loop(dataset):
    """fit's fast path (torch's fused Adam) against the reference it replaced (the per-tensor
    loop), from the same weights on the same batches: the same loss and gradients on the
    first batch, and weights within 1e-5 after 20 steps at lr 1e-3."""
    from maskdp_zoo.training.fit import make_optimizer

    policies = {"fused": make_policy(), "loop": make_policy()}
    optimizers = {
        "fused": make_optimizer(policies["fused"], TrainConfig(lr=1e-3), torch.device("cpu")),
        "loop": torch.optim.Adam(policies["loop"].parameters(), lr=1e-3),
    }
    assert optimizers["fused"].defaults["fused"] and not optimizers["loop"].defaults["fused"]
    stats = dataset.state_stats()
    for policy in policies.values():
        policy.set_normalization(stats)
    for step in range(20):
        grads = {}
        for name, policy in policies.items():
            batch = policy.sample_batch(dataset, 16, np.random.default_rng(step))
            loss, _ = policy(batch)
            optimizers[name].zero_grad()
            loss.backward()
            grads[name] = (loss.detach(), [p.grad.clone() for p in policy.parameters()])
            optimizers[name].step()
        if step == 0:
            assert torch.equal(grads["fused"][0], grads["loop"][0])
            assert all(torch.equal(a, b) for a, b in zip(grads["fused"][1], grads["loop"][1]))
    # attention key biases excepted: their true gradient is zero, so Adam scales rounding noise
    for (k, a), b in zip(policies["fused"].state_dict().items(), policies["loop"].state_dict().values()):
        keep = ~SelfAttention.key_bias_mask(k, a)
        torch.testing.assert_close(a[keep], b[keep], rtol=0, atol=1e-5, msg=k)


def test_resume_after_interrupt_is_exact(dataset, tmp_path):
    args = dict(steps=40, log_every=5, checkpoint_every=10, **FAST)
    whole = make_policy()
    fit(whole, dataset, run_dir=tmp_path / "whole", **args)

    out = fit(make_policy(), dataset, run_dir=tmp_path / "cut", stop_after=27, **args)  # "killed" at 27
    assert out["step"] == 27
    assert read_training_state(tmp_path / "cut")[1]["step"] == 20
    assert [int(r["step"]) for r in log_rows(tmp_path / "cut")] == [5, 10, 15, 20, 25]
    assert not (tmp_path / "cut" / "final").exists()

    resumed = make_policy(seed=123)  # a new process: fresh weights, all state comes from the checkpoint
    out = fit(resumed, dataset, run_dir=tmp_path / "cut", **args)
    assert out["step"] == 40
    for k, v in whole.state_dict().items():
        assert torch.equal(resumed.state_dict()[k], v), k
    rows, ref = log_rows(tmp_path / "cut"), log_rows(tmp_path / "whole")
    assert [int(r["step"]) for r in rows] == list(range(5, 41, 5))  # one row per logged step
    assert [r["loss"] for r in rows] == [r["loss"] for r in ref]
    assert [r["step"] for r in out["history"]] == list(range(5, 41, 5))

    again = make_policy(seed=7)  # resuming a finished run changes nothing
    assert fit(again, dataset, run_dir=tmp_path / "cut", **args)["step"] == 40
    assert all(torch.equal(again.state_dict()[k], v) for k, v in whole.state_dict().items())
    assert len(log_rows(tmp_path / "cut")) == 8


def test_a_run_of_another_model_config_is_not_resumed(dataset, tmp_path):
    fit(make_policy(), dataset, run_dir=tmp_path, steps=10, checkpoint_every=5, **FAST)
    other = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker", loss="masked"))
    before = weights(other)
    with pytest.raises(ValueError, match=r"another model config .*'loss': \('total', 'masked'\)"):
        fit(other, dataset, run_dir=tmp_path, steps=20, **FAST)
    assert all(torch.equal(before[k], v) for k, v in other.state_dict().items())  # its weights are untouched
    acting = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker", goal_history=4))
    assert fit(acting, dataset, run_dir=tmp_path, steps=20, **FAST)["step"] == 20  # acting fields may differ
    state = tmp_path / "checkpoint.json"  # a run saved by an older version: a flat config with a dropped field
    meta = json.loads(state.read_text())
    meta["model_config"].update(query_rows=0.0, goal_slack=0)
    state.write_text(json.dumps(meta))
    assert fit(make_policy(), dataset, run_dir=tmp_path, steps=25, **FAST)["step"] == 25
    meta = json.loads(state.read_text())
    meta["model_config"].update(query_rows=0.5)  # trained with a variant this version lacks
    state.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"'query_rows': \(0.5, None\)"):
        fit(make_policy(), dataset, run_dir=tmp_path, steps=30, **FAST)


def test_checkpoints_are_pickle_free(dataset, tmp_path, monkeypatch):
    fit(make_policy(), dataset, steps=12, log_every=4, checkpoint_every=5, run_dir=tmp_path, stop_after=11, **FAST)
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["step"] == 10 and meta["numpy_rng"]["bit_generator"] == "PCG64"
    assert sorted(p.name for p in tmp_path.glob("checkpoint-*")) == [  # the newest 2 are kept
        "checkpoint-000000005.json",
        "checkpoint-000000005.safetensors",
        meta["tensors"].replace(".safetensors", ".json"),
        meta["tensors"],
    ]
    with safe_open(str(tmp_path / meta["tensors"]), framework="pt") as f:
        keys = set(f.keys())
        assert f.get_tensor("rng.torch").dtype == torch.uint8
    policy = make_policy()
    for name, _ in policy.named_parameters():
        assert {f"model.{name}", f"optim.{name}.exp_avg", f"optim.{name}.exp_avg_sq", f"optim.{name}.step"} <= keys
    assert {"model.state_mean", "model.state_std"} <= keys

    def refuse(*a, **k):
        raise AssertionError("a checkpoint was unpickled")

    for mod, fn in (
        (torch, "load"),
        (importlib.import_module("pickle"), "load"),
        (importlib.import_module("pickle"), "loads"),
    ):
        monkeypatch.setattr(mod, fn, refuse)
    fit(policy, dataset, steps=12, log_every=4, checkpoint_every=5, run_dir=tmp_path, **FAST)  # resumes from 10
    for path in tmp_path.rglob("*"):
        if path.is_file():
            head = path.read_bytes()[:2]
            assert head[:1] != b"\x80" and head != b"PK", f"{path.name} looks like a pickle / torch.save zip"
            if path.suffix == ".safetensors":
                load_file(str(path))
            elif path.suffix == ".json":
                json.loads(path.read_text())


@pytest.mark.parametrize("model_type", sorted(POLICY_CLASSES))
def test_every_policy_trains_and_resumes(model_type, dataset, tmp_path):
    def make():
        torch.manual_seed(0)
        return POLICY_CLASSES[model_type](preset(model_type, "tiny", obs_dim=24, action_dim=6, domain="walker"))

    args = dict(steps=6, log_every=2, checkpoint_every=2, **FAST)
    whole, cut = make(), make()
    fit(whole, dataset, run_dir=tmp_path / "whole", **args)
    fit(cut, dataset, run_dir=tmp_path / "cut", stop_after=5, **args)
    resumed = make()
    fit(resumed, dataset, run_dir=tmp_path / "cut", **args)
    assert all(torch.equal(resumed.state_dict()[k], v) for k, v in whole.state_dict().items())
    assert [int(r["step"]) for r in log_rows(tmp_path / "cut")] == [2, 4, 6]


def test_config_and_arguments(dataset):
    out = fit(
        make_policy(), dataset, config=TrainConfig(steps=4, batch_size=8, log_every=2, seed=3), steps=6, progress=False
    )
    assert out["step"] == 6 and [r["step"] for r in out["history"]] == [2, 4, 6]
    assert out["final"]["lr"] == TrainConfig().lr


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"steps": 2.5}, r"steps must be an int; got 2.5 \(float\)"),
        ({"batch_size": "8"}, r"batch_size must be an int; got '8' \(str\)"),
        ({"batch_size": 0}, r"batch_size, log_every, checkpoint_every and keep_checkpoints must be >= 1"),
        ({"steps": -1}, r"steps and seed must be >= 0"),
        ({"seed": 1.5}, r"seed must be an int"),
        ({"lr": float("nan")}, r"lr must be a finite number >= 0"),
        ({"betas": (0.9,)}, r"betas must be Adam's two decay rates"),
    ],
)
def test_bad_training_arguments_are_refused_before_anything_runs(dataset, tmp_path, bad, message):
    with pytest.raises(ValueError, match=message):
        fit(make_policy(), dataset, run_dir=tmp_path / "run", progress=False, **{"steps": 2, **bad})
    assert not (tmp_path / "run").exists()
    assert TrainConfig(steps=np.int64(3), lr=np.float32(0.5)).steps == 3  # numpy numbers become Python ones


def _torchrun(*args):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node=2",
        str(EXAMPLE),
        "--threads",
        "1",
        "--no-progress",
        *map(str, args),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def test_ddp_two_processes_match_one(data_dir, dataset, tmp_path):
    """2 gloo processes x 8 rows = 1 process x 16 rows, including a resume under DDP."""
    common = [
        "--data",
        data_dir,
        "--run-dir",
        tmp_path / "ddp",
        "--batch-size",
        16,
        "--lr",
        1e-3,
        "--seed",
        0,
        "--log-every",
        5,
        "--checkpoint-every",
        5,
    ]
    _torchrun(*common, "--steps", 10)
    _torchrun(*common, "--steps", 20)  # resumes from step 10 on both ranks
    single = make_policy()
    history = fit(single, dataset, steps=20, seed=0, log_every=5, **FAST)["history"]
    ddp = MaskDP.from_pretrained(tmp_path / "ddp" / "final")

    # The attention key biases have a true gradient of zero (softmax ignores them), so they get
    # pure rounding noise, which Adam scales up to steps of about lr: they are left out.
    # Tolerances come from `python benchmarks/ddp_agreement.py --seeds 0 1 2 3 4` (20 steps):
    # over those seeds the largest weight gap elsewhere was 1.7e-6 and the largest loss gap
    # 9.5e-8 (key biases: up to 7.1e-4); the bounds below are about 10x those.
    for k, v in single.state_dict().items():
        keep = ~SelfAttention.key_bias_mask(k, v)
        torch.testing.assert_close(ddp.state_dict()[k][keep], v[keep], atol=2e-5, rtol=0, msg=k)
    rows = log_rows(tmp_path / "ddp")
    assert [int(r["step"]) for r in rows] == [5, 10, 15, 20]
    np.testing.assert_allclose([float(r["loss"]) for r in rows], [r["loss"] for r in history], atol=1e-6)


def test_pretrain_then_finetune_is_one_call_with_a_fresh_optimiser_and_the_source_on_the_card(dataset, tmp_path):
    pretrained = make_policy()
    fit(pretrained, dataset, steps=6, run_dir=tmp_path / "pre", **FAST)
    src = tmp_path / "pre" / "final"
    tuned = MaskDP.from_pretrained(src)
    start = weights(tuned)
    out = tuned.fit(dataset, steps=4, run_dir=tmp_path / "tune", **FAST)
    assert out["step"] == 4  # counted from 0 in its own run directory, not from the source's 6
    state, _ = read_training_state(tmp_path / "tune")
    assert {int(v) for k, v in state.items() if k.endswith(".step")} == {4}  # Adam's state starts afresh
    assert any(not torch.equal(start[k], v) for k, v in tuned.state_dict().items())
    card = (tmp_path / "tune" / "final" / "README.md").read_text()
    assert f"Started from the weights of `{src}`" in card and "4 steps" in card
    assert "Started from initial weights" in (src / "README.md").read_text()
