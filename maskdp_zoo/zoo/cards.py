"""Write each zoo model's measured results into its model card.

`maskdp-zoo benchmark --update-cards` calls `update_cards` with its results: every model that
was evaluated gets its rows (and the command that produced them) in the "## Results" section
of `checkpoints/<name>/README.md`, which is replaced whole; the rest of the card is kept.
Cards are rewritten atomically.
"""
from __future__ import annotations

from pathlib import Path

from maskdp_zoo.evaluation.report import markdown
from maskdp_zoo.fileio import atomic_write_text
from maskdp_zoo.hub import bundled_dir

HEADING = "## Results"


def results_section(rows: list[dict], command: str) -> str:
    text = markdown(rows).replace("#### ", "### ")
    return "\n".join([HEADING, "", f"Printed by `{command}`:", "", text.strip(), ""])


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
    """Rewrite the results section of every evaluated model's card; returns the cards written."""
    root = Path(root) if root else bundled_dir()
    written = []
    for name in dict.fromkeys(r["model"] for r in results if r.get("model")):
        card = root / name / "README.md"
        if not card.parent.is_dir():
            raise FileNotFoundError(f"no checkpoint folder {card.parent} for model {name!r}")
        old = card.read_text() if card.exists() else f"# {name}\n"
        atomic_write_text(card, replace_section(old, results_section([r for r in results if r.get("model") == name], command)))
        written.append(card)
    return written
