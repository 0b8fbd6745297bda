"""``ShapeSortEnv``'s class docstring as Markdown: its ``## Heading`` sections and its variant notes.

The docstring is written in Gymnasium's style, Markdown headings and tables, with
reStructuredText roles (:class:`X`) in its text; the pages are MyST, so the roles are rewritten
as MyST roles that point at the API page.
"""

from __future__ import annotations

import inspect
import re

_ROLE = re.compile(r":(?:py:)?(class|func|meth|mod|attr|exc|data):`~?([^`]+)`")
_BULLET = re.compile(r"^- \*\*(?P<name>[^*]+)\*\*(?: \((?P<qualifier>[^)]+)\))?[:,]?\s*(?P<text>.*)$")
#: Where a role's bare name is documented on the API page.
_API_NAMES = {"ShapeSortEnv": "shapesort.ShapeSortEnv", "SortTask": "shapesort.rules.task.SortTask"}


def _api_target(name: str) -> str:
    from shapesort import errors

    if name in _API_NAMES:
        return _API_NAMES[name]
    return f"shapesort.errors.{name}" if isinstance(getattr(errors, name, None), type) else name


def to_myst(text: str) -> str:
    """reStructuredText roles in docstring text as MyST roles, pointed at the API page."""
    return _ROLE.sub(lambda m: f"{{py:{m.group(1)}}}`~{_api_target(m.group(2))}`", text)


def docstring_sections(cls: type) -> dict[str, str]:
    """The docstring's ``## Heading`` sections, by heading, each dedented and stripped."""
    sections: dict[str, list[str]] = {}
    current: list[str] = []
    for line in (inspect.getdoc(cls) or "").splitlines():
        if line.startswith("## "):
            current = sections.setdefault(line[3:].strip(), [])
        else:
            current.append(line)
    return {name: to_myst("\n".join(lines).strip()) for name, lines in sections.items()}


def variant_notes(variants: str) -> dict[str, str]:
    """The Variants section's bullets (``- **Actions** (continuous): ...``) by ``Actions (continuous)``."""
    notes: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in variants.splitlines():
        bullet = _BULLET.match(line)
        if bullet:
            key = bullet["name"] + (f" ({bullet['qualifier']})" if bullet["qualifier"] else "")
            current = notes.setdefault(key, [bullet["text"]])
        elif current is not None and (line.startswith("  ") or not line.strip()):
            current.append(line[2:])
        else:
            current = None
    return {key: "\n".join(lines).strip() for key, lines in notes.items()}
