"""The `maskdp-zoo` command line. Each subcommand lives in `maskdp_zoo/commands/<name>.py`
and defines `add_arguments(parser)` and `run(args) -> int`; its module docstring is its help."""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = {
    "demo": "maskdp_zoo.commands.demo",
    "list": "maskdp_zoo.commands.list",
    "eval": "maskdp_zoo.commands.eval",
    "collect": "maskdp_zoo.commands.collect",
    "suites": "maskdp_zoo.commands.suites",
    "train-expert": "maskdp_zoo.commands.train_expert",
    "train-zoo": "maskdp_zoo.commands.train_zoo",
    "benchmark": "maskdp_zoo.commands.benchmark",
    "video": "maskdp_zoo.commands.video",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="maskdp-zoo", description="MaskDP zoo: environments, data, experts and models."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        doc = (module.__doc__ or "").strip()
        p = sub.add_parser(
            name,
            help=doc.splitlines()[0] if doc else None,
            description=doc,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args._argv = argv  # the command line as given, for records such as model cards
    return int(args._run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
