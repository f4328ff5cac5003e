"""Reproduce the paper's comparison on the bundled zoo; writes results/ (JSON, markdown, PNG).

Single-goal and multi-goal reaching: MaskDP (closed and open loop) against Goal-MLP, Goal-GPT
and random; skill prompting at 20 / 40 / 60 steps: MaskDP against GPT, as a fraction of the
expert's return. Every method gets the same budget. Examples:

  maskdp-zoo benchmark                          # everything, 3 suite seeds
  maskdp-zoo benchmark --small                  # minutes: seed 0, 10 entries per suite, prompts at 60
  maskdp-zoo benchmark --small --jobs 2         # the same results in about half the time on 2 cores
  maskdp-zoo benchmark --domain walker --kind goal
  maskdp-zoo benchmark --small --update-cards   # also write each model's results into its card
"""

from __future__ import annotations

from maskdp_zoo.commands.common import check_distinct, check_writable_dir, nonnegative_int, positive_int


def add_arguments(p):
    from maskdp_envs.tasks import TASKS, ZOO_DOMAINS

    p.add_argument(
        "--domain",
        nargs="+",
        default=list(ZOO_DOMAINS),
        choices=list(TASKS),
        help=f"default: the domains with a bundled zoo ({' '.join(ZOO_DOMAINS)})",
    )
    p.add_argument(
        "--kind", nargs="+", default=["goal", "multigoal", "prompt"], choices=["goal", "multigoal", "prompt"]
    )
    p.add_argument("--seeds", type=nonnegative_int, nargs="+", default=[0, 1, 2])
    p.add_argument("--limit", type=positive_int, default=None, help="only the first N entries of each suite")
    p.add_argument(
        "--horizon", type=positive_int, nargs="+", default=[20, 40, 60], help="prompt horizons (default: 20 40 60)"
    )
    p.add_argument(
        "--small",
        action="store_true",
        help="seed 0, 10 entries per suite, prompts at 60 steps only (overrides --seeds/--limit/--horizon)",
    )
    p.add_argument("--num-envs", type=positive_int, default=16)
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=1,
        help="worker processes sharing the evaluations, each on --threads torch threads (default: 1; one per "
        "core is fastest, and every number is the same whatever the count)",
    )
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument(
        "--update-cards",
        action="store_true",
        help="write each evaluated model's results, with this command, into its model card",
    )


def run(args) -> int:
    import json
    from pathlib import Path

    from maskdp_zoo.evaluation.harness import check_seeds
    from maskdp_zoo.evaluation.report import write
    from maskdp_zoo.fileio import atomic_write_text
    from maskdp_zoo.zoo.benchmark import run_benchmark

    args.seeds = check_seeds(args.seeds)  # distinct: a repeated seed would count its episodes twice
    for option, values in (("--domain", args.domain), ("--kind", args.kind), ("--horizon", args.horizon)):
        check_distinct(option, values)

    check_writable_dir(args.out, "--out")
    seeds, limit, horizons = ([0], 10, [60]) if args.small else (args.seeds, args.limit, args.horizon)
    bench = run_benchmark(
        args.domain, args.kind, seeds=seeds, limit=limit, num_envs=args.num_envs, horizons=horizons, jobs=args.jobs
    )
    if not bench["results"]:
        print(
            f"no zoo models to benchmark (missing: {', '.join(bench['missing'])}); train them with "
            "`maskdp-zoo train-zoo --domain <domain>`"
        )
        return 1
    out = Path(args.out)
    js, md = write(bench["results"], out, stem="benchmark")
    atomic_write_text(
        out / "benchmark_meta.json", json.dumps({k: v for k, v in bench.items() if k != "results"}, indent=2) + "\n"
    )
    charts = [] if args.no_plots else _charts(bench["results"], out)
    for stale in stale_charts(out, charts):  # an earlier run's charts would sit beside these results
        stale.unlink()
    print(md.read_text())
    if args.update_cards:
        from maskdp_zoo.zoo.cards import update_cards

        for card in update_cards(bench["results"], "maskdp-zoo " + " ".join(args._argv)):
            print(f"updated {card}")
    if bench["missing"]:
        print(f"skipped (not in the zoo): {', '.join(bench['missing'])}")
    print(f"wrote {js}, {md}" + "".join(f", {c}" for c in charts))
    return 0


CHART_NAMES = ("single_goal*.png", "multi_goal*.png", "prompt_*.png")  # what `plots.all_charts` draws


def stale_charts(out, drawn: list) -> list:
    """The charts in `out` that this run did not draw: an earlier run's, of other results."""
    from pathlib import Path

    kept = {Path(c).resolve() for c in drawn}
    return [p for pattern in CHART_NAMES for p in sorted(out.glob(pattern)) if p.resolve() not in kept]


def _charts(results, out):
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        print('matplotlib is not installed, so no PNG charts were drawn; `pip install -e ".[bench]"` adds it')
        return []
    from maskdp_zoo.evaluation.plots import all_charts

    return all_charts(results, out)
