"""Loaded by pytest before any test module: importing the envs package first pins the CPU
code paths (`maskdp_envs.kernels`) before numpy or torch load their kernels."""

import maskdp_envs  # noqa: F401
