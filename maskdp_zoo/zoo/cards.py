"""Write each zoo model's measured results into its model card.

`maskdp-zoo benchmark --update-cards` calls `update_cards` with its results. Every model that
was evaluated keeps its rows in `checkpoints/<name>/results.json`, each with the command that
printed it, the sha256 of the weights it measured, the acting fields of the config it acted
with (`goal_slack`, `goal_history`, ...) and its win/loss calls against the other methods of
that run (by 95% IQM interval: better / worse only where they do not overlap). A new run
replaces the rows it measured again (same kind, task, method, horizon) and keeps the others,
so results measured by separate commands add up. Rows measured on other weights (the model
was retrained since), with other acting fields (its config.json was changed since) or on
another software stack (rollouts differ) are dropped, so a card never shows numbers its
checkpoint does not give. The card's "## Results" section is then rendered from that file,
one table group per command; the rest of the card is kept. Files are rewritten atomically.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from maskdp_envs import stack
from maskdp_zoo.evaluation.report import calls_against, markdown
from maskdp_zoo.fileio import atomic_write_text, sha256
from maskdp_zoo.hub import bundled_dir
from maskdp_zoo.models.configs import ACTING_FIELDS, ActingConfig

HEADING = "## Results"
NOT_MEASURED = (
    HEADING + "\n\nNot measured yet: `maskdp-zoo benchmark --update-cards` writes them here, with its "
    "command and seeds.\n"
)


def row_key(r: dict) -> tuple:
    return (r["kind"], r["task"], r["method"], r.get("horizon"))


def results_section(rows: list[dict]) -> str:
    """Markdown for rows that each carry their "command": one group of tables per command."""
    lines = [HEADING, ""]
    for command in dict.fromkeys(r["command"] for r in rows):
        group = [r for r in rows if r["command"] == command]
        acting = next((r["acting"] for r in group if r.get("acting")), None)
        lines += [
            f"Printed by `{command}`"
            + (f", acting with {json.dumps(acting, sort_keys=True)}" if acting else "")
            + f", on {stack.describe(group[0]['stack'])}:",
            "",
            markdown([r for r in rows if r["command"] == command]).replace("#### ", "### ").strip(),
            "",
        ]
    return "\n".join(lines)


def replace_section(card: str, section: str) -> str:
    """`card` with its "## Results" section (up to the next "## " heading) replaced by `section`,
    or with `section` appended when it has none."""
    lines = card.rstrip("\n").split("\n")
    if HEADING not in lines:
        return "\n".join(lines + ["", section])
    start = lines.index(HEADING)
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    return (
        "\n".join(lines[:start] + section.rstrip("\n").split("\n") + ([""] + lines[end:] if end < len(lines) else []))
        + "\n"
    )


def update_cards(results: list[dict], command: str, root: str | Path | None = None) -> list[Path]:
    """Merge these results into every evaluated model's results.json and re-render its card's
    results section; returns the cards written."""
    root = Path(root) if root else bundled_dir()
    written = []
    for name in dict.fromkeys(r["model"] for r in results if r.get("model")):
        folder = root / name
        if not folder.is_dir():
            raise FileNotFoundError(f"no checkpoint folder {folder} for model {name!r}")
        weights, acting = weights_sha256(folder), acting_fields(folder)
        new = [
            {
                **r,
                "calls": calls_against(results, r),  # against the other methods of this run
                "command": command,
                "weights_sha256": weights,
                "acting": acting,
                "stack": stack.current(),
            }
            for r in results
            if r.get("model") == name
        ]
        fresh = {row_key(r) for r in new}
        rows = [r for r in current_rows(folder) if row_key(r) not in fresh] + new
        atomic_write_text(folder / "results.json", json.dumps(rows, indent=2) + "\n")
        written.append(render_card(folder, rows))
    return written


def weights_sha256(folder: Path) -> str | None:
    weights = folder / "model.safetensors"
    return sha256(weights) if weights.exists() else None


def acting_fields(folder: Path) -> dict:
    """The acting fields of `folder`'s config.json (mode aside: each row's method names it)."""
    try:
        config = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError):
        return {}
    acting = config.get("acting") if isinstance(config.get("acting"), dict) else config  # flat: older layout
    return _with_defaults({k: acting[k] for k in ACTING_FIELDS if k in acting})


def _with_defaults(acting: dict) -> dict:
    """Acting fields a row or config does not record count as their defaults."""
    defaults = dataclasses.asdict(ActingConfig())
    return {k: acting.get(k, defaults[k]) for k in ACTING_FIELDS if k != "mode"}


def current_rows(folder: Path) -> list[dict]:
    """The rows of `folder`'s results.json that were measured on its present weights, on this
    software stack and, where a row records them, with its present acting fields."""
    store = folder / "results.json"
    rows = json.loads(store.read_text()) if store.exists() else []
    weights, acting = weights_sha256(folder), acting_fields(folder)
    now = stack.current()
    return [
        r
        for r in rows
        if r.get("weights_sha256") == weights
        and _with_defaults(r.get("acting", acting)) == acting
        and r.get("stack") == now
    ]


def render_card(folder: Path, rows: list[dict] | None = None) -> Path:
    """Re-render the card's results section from `rows` (default: the results of its present
    weights); with none, the section says they are not measured yet and the card is left as
    written (for a fresh export)."""
    rows = current_rows(folder) if rows is None else rows
    card = folder / "README.md"
    if rows:
        old = card.read_text() if card.exists() else f"# {folder.name}\n"
        atomic_write_text(card, replace_section(old, results_section(rows)))
    elif card.exists() and HEADING in card.read_text().split("\n"):  # its old rows no longer hold
        atomic_write_text(card, replace_section(card.read_text(), NOT_MEASURED))
    return card
