"""The benchmarks' own accounting, where a silent error would move a reported figure."""

import importlib.util
from pathlib import Path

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
