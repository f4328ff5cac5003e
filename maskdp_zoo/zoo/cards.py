"""Write each zoo model's measured results into its model card.

`maskdp-zoo benchmark --update-cards` calls `update_cards` with its results. Every model that
was evaluated keeps its rows in `checkpoints/<name>/results.json`, each with the command that
printed it and the sha256 of the weights it measured; a new run replaces the rows it measured
again (same kind, task, method, horizon) and keeps the others, so results measured by separate
commands add up. Rows measured on other weights (the model was retrained since) are dropped,
so a card never shows a retrained model with its predecessor's numbers. The card's
"## Results" section is then rendered from that file, one table group per command; the rest of
the card is kept. Files are rewritten atomically.
"""
from __future__ import annotations

import json
from pathlib import Path

from maskdp_zoo.evaluation.report import markdown
from maskdp_zoo.fileio import atomic_write_text, sha256
from maskdp_zoo.hub import bundled_dir

HEADING = "## Results"


def row_key(r: dict) -> tuple:
    return (r["kind"], r["task"], r["method"], r.get("horizon"))


def results_section(rows: list[dict]) -> str:
    """Markdown for rows that each carry their "command": one group of tables per command."""
    lines = [HEADING, ""]
    for command in dict.fromkeys(r["command"] for r in rows):
        lines += [f"Printed by `{command}`:", "",
                  markdown([r for r in rows if r["command"] == command]).replace("#### ", "### ").strip(), ""]
    return "\n".join(lines)


def replace_section(card: str, section: str) -> str:
    """`card` with its "## Results" section (up to the next "## " heading) replaced by `section`,
    or with `section` appended when it has none."""
    lines = card.rstrip("\n").split("\n")
    if HEADING not in lines:
        return "\n".join(lines + ["", section])
    start = lines.index(HEADING)
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    return "\n".join(lines[:start] + section.rstrip("\n").split("\n") + ([""] + lines[end:] if end < len(lines) else [])) + "\n"


def update_cards(results: list[dict], command: str, root: str | Path | None = None) -> list[Path]:
    """Merge these results into every evaluated model's results.json and re-render its card's
    results section; returns the cards written."""
    root = Path(root) if root else bundled_dir()
    written = []
    for name in dict.fromkeys(r["model"] for r in results if r.get("model")):
        folder = root / name
        if not folder.is_dir():
            raise FileNotFoundError(f"no checkpoint folder {folder} for model {name!r}")
        weights = weights_sha256(folder)
        new = [{**r, "command": command, "weights_sha256": weights} for r in results if r.get("model") == name]
        fresh = {row_key(r) for r in new}
        rows = [r for r in current_rows(folder) if row_key(r) not in fresh] + new
        atomic_write_text(folder / "results.json", json.dumps(rows, indent=2) + "\n")
        written.append(render_card(folder, rows))
    return written


def weights_sha256(folder: Path) -> str | None:
    weights = folder / "model.safetensors"
    return sha256(weights) if weights.exists() else None


def current_rows(folder: Path) -> list[dict]:
    """The rows of `folder`'s results.json that were measured on its present weights."""
    store = folder / "results.json"
    rows = json.loads(store.read_text()) if store.exists() else []
    weights = weights_sha256(folder)
    return [r for r in rows if r.get("weights_sha256") == weights]


def render_card(folder: Path, rows: list[dict] | None = None) -> Path:
    """Re-render the card's results section from `rows` (default: the results of its present
    weights); with none, the section says they are not measured yet and the card is left as
    written (for a fresh export)."""
    rows = current_rows(folder) if rows is None else rows
    card = folder / "README.md"
    if rows:
        old = card.read_text() if card.exists() else f"# {folder.name}\n"
        atomic_write_text(card, replace_section(old, results_section(rows)))
    return card
