"""The benchmarks' own accounting, where a silent error would move a reported figure."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from maskdp_zoo.models.layers import SelfAttention

ROOT = Path(__file__).resolve().parents[1]


def load_benchmark(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_model_speed_counts_the_flops_of_attention_on_cpu():
    """Torch's counter leaves the CPU attention kernel out; the benchmark's counter must not:
    QK^T and PV forward, and the 4 products of their gradients backward, 2 B L^2 W FLOPs each
    over the heads."""
    model_speed = load_benchmark("model_speed")
    B, L, W, H = 3, 10, 32, 4
    attn = SelfAttention(W, H)
    x = torch.randn(B, L, W, requires_grad=True)
    with model_speed.flop_counter() as counter:
        attn(x).sum().backward()
    per_op = {str(op): n for op, n in counter.get_flop_counts()["Global"].items()}
    linear = sum(n for op, n in per_op.items() if op in ("aten.mm", "aten.addmm"))
    assert linear == 3 * 2 * B * L * W * (3 * W + W)  # qkv and proj: forward, dX and dW
    assert counter.get_total_flops() - linear == 6 * 2 * B * L * L * W


@pytest.mark.parametrize("loss", ["masked", "total"])
def test_the_training_step_gives_the_reference_implementations_loss_and_gradients(loss):
    """`fit`'s step (with the masked loss only the hidden tokens decoded; tokens moved by
    `take_rows`) against the benchmark's reference (every token decoded, tokens moved by
    torch.gather and placed by torch.where, as the model was first written), on fixed
    batches at every mask ratio of the config."""
    from maskdp_zoo import MaskDP, preset

    model_speed = load_benchmark("model_speed")
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker", loss=loss))
    params = [p for p in policy.parameters() if p.requires_grad]
    for b in model_speed.ratio_batches(policy, 8):
        fast, _ = policy(b)
        with model_speed.gathers():
            reference, _ = model_speed.full_decoding_loss(policy, b)
        torch.testing.assert_close(fast, reference, rtol=1e-5, atol=1e-7)
        for g_fast, g_ref in zip(torch.autograd.grad(fast, params), torch.autograd.grad(reference, params)):
            torch.testing.assert_close(g_fast, g_ref, atol=1e-6, rtol=1e-4)


def test_the_reference_moves_tokens_as_take_rows_does():
    """`take_rows` gives torch.gather's values and gradients, with gather and with index_select."""
    from maskdp_zoo.models.layers import take_rows

    model_speed = load_benchmark("model_speed")
    for B, L, M in ((1, 12, 7), (5, 64, 40)):  # below and above GATHER_ROWS moved rows
        x = torch.randn(B, L, 8, requires_grad=True)
        index = torch.stack([torch.randperm(L)[:M] for _ in range(B)])
        g = torch.randn(B, M, 8)
        fast, slow = take_rows(x, index), model_speed.gather_rows(x, index)
        assert torch.equal(fast, slow)
        assert torch.equal(*(torch.autograd.grad(y, x, g)[0] for y in (fast, slow)))


def test_the_episode_replay_makes_the_model_calls_act_made():
    """`whole_episodes` times a batched episode's model calls alone, replayed from what act
    handed the model: one call per step, the same actions when replayed, and the model's own
    method back in place afterwards."""
    import numpy as np

    from maskdp_zoo import MaskDP, preset

    model_speed = load_benchmark("model_speed")
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", "tiny", obs_dim=24, action_dim=6, domain="walker")).eval()
    many = model_speed.goal_obs(4, 24, budget=5)
    acted = []

    def play():
        policy.reset()
        for k in range(5):
            acted.append(policy.act({**many, "time_left": np.full((4, 1), 5 - k, np.float32)}, kind="goal"))

    calls = model_speed.episode_model_calls(policy, play)
    assert len(calls) == 5 and "inpaint" not in policy.model.__dict__
    with torch.inference_mode():
        replayed = [policy.model.inpaint(*args, **kwargs)[1].numpy() for args, kwargs in calls]
    assert all(np.array_equal(a, r) for a, r in zip(acted, replayed))


def test_act_without_its_model_call_acts_as_act_does():
    """act_instructions.py times act() with its model call replaced by that call's result, as
    what act adds; that path must give act's own action, and leave the model's method in place."""
    act_instructions = load_benchmark("act_instructions")
    paths = act_instructions.paths()
    action = paths["act1"]()
    assert np.array_equal(paths["act1_without_model"](), action)
    assert np.array_equal(paths["act1"](), action)  # the real model call again
