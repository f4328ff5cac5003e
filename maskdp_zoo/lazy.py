"""Package attributes imported on first use (PEP 562), so light entry points (the command
line's parser, `import maskdp_envs`) do not pay for importing torch."""

from __future__ import annotations

import importlib


def lazy_attributes(package: str, names: dict[str, str], namespace: dict):
    """A module `__getattr__` for `package`: `names` maps each attribute to the module that
    defines it; the first access imports it and caches it in `namespace`."""

    def __getattr__(name: str):
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(names[name]), name)
        namespace[name] = value
        return value

    return __getattr__
