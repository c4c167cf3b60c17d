"""docs/parameters.md is what the laws' typed fields say (regenerate it with
``armbench controllers --markdown > docs/parameters.md``)."""

from __future__ import annotations

from pathlib import Path

from armbench.control import catalog, describe, parameters_markdown

DOC = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"


def test_the_parameter_reference_is_generated_from_the_laws():
    assert DOC.read_text(encoding="utf-8") == parameters_markdown(), (
        "docs/parameters.md is stale: run `armbench controllers --markdown > docs/parameters.md`"
    )


def test_every_built_in_law_and_parameter_is_in_it():
    text = parameters_markdown()
    for row in catalog():
        if row["module"].startswith("armbench."):
            assert f"\n## {row['name']}\n" in text
            for p in describe(row["name"])["parameters"]:
                assert f"| {p['name']} | " in text, (row["name"], p["name"])
