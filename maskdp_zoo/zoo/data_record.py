"""The data an offline-RL results root was measured on, kept beside its results.

`finetune` writes ``<results_root>/<domain>-<task>/data.json`` from the exploratory
dataset's metadata: which data it was (seed, recipe, size), the mean return of its episodes,
the committed expert's return and the software stack it was built with. The report reads
it, so the committed results print the data's and the expert's returns (and the scores
normalised by the expert's) on a machine that has not rebuilt the data. A results root
never mixes data: a run on data other than the recorded one is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

DATA_FILE = "data.json"
# what says which data it is (a different value means different episodes)
IDENTITY = ("kind", "domain", "seed", "recipe", "episodes", "transitions", "mean_return")
KEPT = (*IDENTITY, "expert_return", "stack")


def data_record_path(results_root, domain: str, task: str) -> Path:
    return Path(results_root) / f"{domain}-{task}" / DATA_FILE


def read_data_record(results_root, domain: str, task: str) -> dict:
    """The recorded data summary ({} if there is none)."""
    from maskdp_zoo.fileio import read_json_record

    return read_json_record(data_record_path(results_root, domain, task), "the data these results were measured on")


def record_data(results_root, domain: str, task: str, meta: dict) -> Path:
    """Write (atomically) the summary of the dataset metadata `meta`, after checking that the
    results root holds no results of other data."""
    from maskdp_zoo.fileio import atomic_write_text

    if not meta:
        raise ValueError(f"the {domain}-{task} dataset has no metadata; rebuild it with `maskdp-zoo collect`")
    stored = read_data_record(results_root, domain, task)
    differ = [k for k in IDENTITY if k in stored and stored[k] != meta.get(k)]
    path = data_record_path(results_root, domain, task)
    if differ:
        raise ValueError(
            f"{path.parent} holds results measured on other data ({', '.join(differ)} differ from this "
            "dataset's); rebuild the data with the recorded recipe, or pass another --results-root and --run-root"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    summary = {k: meta[k] for k in KEPT if k in meta}
    return atomic_write_text(path, json.dumps(summary, indent=1, sort_keys=True) + "\n")
