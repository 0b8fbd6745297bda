"""What the docs scripts share: where the env pages and GIFs live, their names, and the manifest.

The manifest (``docs/_static/envs/manifest.json``), written by ``gen_gifs.py``, says for each
registered id whose policy its GIF shows, so that ``gen_env_pages.py`` can say so on the page.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parents[1]
ENV_PAGES = DOCS / "envs"
GIFS = DOCS / "_static" / "envs"
MANIFEST = GIFS / "manifest.json"
POLICIES = ("trained", "oracle")


def slug(env_id: str) -> str:
    """The file name stem of an id's page and GIF: ``shapesort/ShapeSort6-v0`` -> ``shapesort6-v0``."""
    return env_id.rpartition("/")[2].lower()


def short_name(env_id: str) -> str:
    """The id without its namespace: ``ShapeSort6-v0``."""
    return env_id.rpartition("/")[2]


def read_manifest() -> dict[str, dict[str, Any]]:
    """The manifest's entries by env id; empty when no GIF was made yet."""
    if not MANIFEST.is_file():
        return {}
    entries: dict[str, dict[str, Any]] = json.loads(MANIFEST.read_text(encoding="utf-8"))
    for env_id, entry in entries.items():
        if entry.get("policy") not in POLICIES:
            raise ValueError(f"{MANIFEST}: {env_id}: policy must be one of {POLICIES}, got {entry.get('policy')!r}")
    return entries


def entry_files(entry: dict[str, Any]) -> list[str]:
    """The files under GIFS that a manifest entry names: its GIF, and its observations' GIF if any."""
    return [entry[key] for key in ("file", "observation_file") if key in entry]


def write_manifest(entries: dict[str, dict[str, Any]]) -> None:
    """Write the manifest, sorted, so that a rerun that changes nothing leaves the file as it was."""
    MANIFEST.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(dict(sorted(entries.items())), indent=2, sort_keys=True)
    MANIFEST.write_text(text + "\n", encoding="utf-8")
