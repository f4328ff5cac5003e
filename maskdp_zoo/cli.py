"""The `maskdp-zoo` command line. Each subcommand lives in `maskdp_zoo/commands/<name>.py`
and defines `add_arguments(parser)` and `run(args) -> int`; its module docstring is its help."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from maskdp_zoo.commands.common import positive_int

COMMANDS = {
    "demo": "maskdp_zoo.commands.demo",
    "list": "maskdp_zoo.commands.list",
    "eval": "maskdp_zoo.commands.eval",
    "collect": "maskdp_zoo.commands.collect",
    "suites": "maskdp_zoo.commands.suites",
    "export": "maskdp_zoo.commands.export",
    "train-expert": "maskdp_zoo.commands.train_expert",
    "train-zoo": "maskdp_zoo.commands.train_zoo",
    "finetune": "maskdp_zoo.commands.finetune",
    "benchmark": "maskdp_zoo.commands.benchmark",
    "video": "maskdp_zoo.commands.video",
}


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is the one line `maskdp-zoo <cmd>: error: ...` (see --help)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (--help shows the usage)\n")


def build_parser() -> argparse.ArgumentParser:
    from maskdp_zoo import __version__

    parser = _Parser(prog="maskdp-zoo", description="MaskDP zoo: environments, data, experts and models.")
    parser.add_argument("--version", action="version", version=f"maskdp-zoo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    parser.commands = {}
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
        p.add_argument(
            "--threads",
            type=positive_int,
            default=1,
            help="torch CPU threads (default: 1; these models are too small to gain from more, and on a busy "
            "machine more threads run slower)",
        )
        p.add_argument("--debug", action="store_true", help="on an error, show the full traceback")
        p.set_defaults(_run=module.run, _name=name, _torch=getattr(module, "USES_TORCH", True))
        parser.commands[name] = p
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand. A user error (a bad argument value, a missing or corrupt file, an
    unknown model...) is one line on stderr, `maskdp-zoo <cmd>: error: ...`, and exit code 2;
    `--debug` shows the traceback instead."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # name the subcommand, as its own errors do
        parser.commands[args._name].error(f"unrecognized arguments: {' '.join(unknown)}")
    args._argv = [a for a in argv if a != "--debug"]  # the command line as given, for records such as model cards
    from maskdp_envs.tasks import quiet_settotalmass

    quiet_settotalmass()
    try:
        _set_threads(args.threads, torch_too=args._torch)
        return int(args._run(args) or 0)
    except BrokenPipeError:  # the reader went away (`maskdp-zoo list | head -1`): nothing left to say
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - so the interpreter's final flush stays quiet
        return 1
    except KeyboardInterrupt as err:  # Ctrl-C: one line, and the shell's exit code for SIGINT
        if args.debug:
            raise
        print(f"\nmaskdp-zoo {args._name}: interrupted{': ' + str(err) if str(err) else ''}", file=sys.stderr)
        return 130
    except SystemExit as err:
        if err.code is None or isinstance(err.code, int):
            raise
        if args.debug:
            raise
        return _error(args._name, str(err.code))
    except Exception as err:  # noqa: BLE001 - the CLI's boundary: every failure becomes one line
        if args.debug:
            raise
        text = str(err) if isinstance(err, (ValueError, FileNotFoundError)) else f"{type(err).__name__}: {err}"
        return _error(args._name, text)


def _set_threads(threads: int, torch_too: bool = True) -> None:
    """One torch thread per process unless asked (set before any work, and for OpenMP children).
    A command whose module sets `USES_TORCH = False` (`list`) does not import torch at all: it
    costs about a second and a half."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    if torch_too:
        import torch

        torch.set_num_threads(threads)
    from maskdp_zoo.threads import set_default_threads

    set_default_threads(threads)  # what fit, evaluate and episode_returns run on


def _error(command: str, message: str) -> int:
    _close_progress_bars()
    first = " ".join(message.strip().split("\n")[0].split()) or "failed"
    print(f"maskdp-zoo {command}: error: {first} (--debug shows the traceback)", file=sys.stderr)
    return 2


def _close_progress_bars() -> None:
    """Close the tqdm bars a failure left open (each ends or clears its line), so the error
    that follows starts on a line of its own instead of after a bar."""
    tqdm = sys.modules.get("tqdm")
    for bar in list(getattr(getattr(tqdm, "tqdm", None), "_instances", ())):
        bar.close()


if __name__ == "__main__":
    sys.exit(main())
