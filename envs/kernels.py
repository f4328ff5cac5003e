"""The CPU code paths that decide the last bits, pinned like the package versions.

The same float arithmetic can round differently on AVX2 and AVX-512 CPUs, because the
libraries under numpy and torch pick their kernels from the CPU:

- numpy's OpenBLAS (Jaco's inverse kinematics, via `numpy.linalg`): Haswell kernels on an
  AVX2 CPU, SkylakeX ones on an AVX-512 CPU, whose episode starts then differ in the last bit;
- torch's oneDNN (float32 products in training): AVX2 or AVX-512 kernels, whose last-bit
  differences a training run amplifies (offline RL's return after 20k steps moves by tens of
  percent on a seed);
- torch's own ATen kernels (LayerNorm, softmax and attention, GELU): AVX2 or AVX-512 code,
  whose last-bit differences a goal-reaching rollout of a transformer policy amplifies (a
  100-entry multi-goal suite's per-entry scores moved by up to 1.07).

`pin()` asks all three for their AVX2 paths (OpenBLAS and ATen only on a CPU that would
otherwise leave them, since forcing a kernel a CPU lacks would crash it). Importing `maskdp_envs` calls it,
before it imports numpy, so the command line, the tests and the benchmarks run the paths the
recorded numbers were made on (docs/reproducibility.md). In a process that imported numpy
first, OpenBLAS has already chosen; oneDNN, which reads its variable at its first kernel, is
still capped. A value already in the environment wins (`ONEDNN_MAX_CPU_ISA=ALL` lets oneDNN
pick).
"""

from __future__ import annotations

import os

ISA_VARIABLE = "ONEDNN_MAX_CPU_ISA"
PINNED_ISA = "AVX2"
OPENBLAS_VARIABLE = "OPENBLAS_CORETYPE"
PINNED_OPENBLAS = "Haswell"  # OpenBLAS's AVX2 kernels, the ones it runs on AVX2 CPUs
ATEN_VARIABLE = "ATEN_CPU_CAPABILITY"
PINNED_ATEN = "avx2"  # ATen's AVX2 kernels, the ones it runs on AVX2 CPUs
CAPS = (ISA_VARIABLE, OPENBLAS_VARIABLE, "MKL_ENABLE_INSTRUCTIONS", ATEN_VARIABLE)  # recorded if set


def pin() -> None:
    """Cap oneDNN at `PINNED_ISA` and, on an AVX-512 CPU, OpenBLAS at its Haswell kernels and
    ATen at its AVX2 ones, unless the environment already says otherwise. OpenBLAS reads its
    variable when numpy loads it, oneDNN at its first kernel, ATen at its first vectorised op."""
    os.environ.setdefault(ISA_VARIABLE, PINNED_ISA)
    if cpu_isa() == "AVX512":
        os.environ.setdefault(OPENBLAS_VARIABLE, PINNED_OPENBLAS)
        os.environ.setdefault(ATEN_VARIABLE, PINNED_ATEN)


def cpu_flags() -> set[str]:
    """The CPU's feature flags (empty where /proc/cpuinfo cannot be read)."""
    try:
        with open("/proc/cpuinfo") as f:
            return set(next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), []))
    except OSError:
        return set()


def cpu_isa() -> str:
    """The CPU's widest vector instruction set: AVX512, AVX2, pre-AVX2, or unknown."""
    flags = cpu_flags()
    if not flags:
        return "unknown"
    return "AVX512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "pre-AVX2"


def describe() -> str:
    """One line for records: the caps in force and the CPU they run on, e.g.
    "ONEDNN_MAX_CPU_ISA=AVX2, OPENBLAS_CORETYPE=Haswell, on an AVX512 CPU"."""
    caps = ", ".join(f"{v}={os.environ[v]}" for v in CAPS if os.environ.get(v))
    return f"{caps or 'unpinned'}, on an {cpu_isa()} CPU"
