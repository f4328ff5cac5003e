"""Subcommands of the `maskdp-zoo` CLI, one module each."""
