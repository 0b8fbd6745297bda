"""The docs site's own Sphinx hooks: docstrings that are not reStructuredText, and linked folders.

- ``ShapeSortEnv``'s docstring is the env's spec in Gymnasium's style, with Markdown headings
  (``## Rewards``) and pipe tables, which autodoc would read as reStructuredText line blocks and
  substitutions. Its headings become rubrics and its tables list-tables, so the API page shows
  the same spec as the env pages without a warning.
- The docstring under each field of an options dataclass (``TrainConfig``) is that field's
  ``--help``: plain text, not reStructuredText (``|TD error|`` is not a substitution), and not
  napoleon's "type: description" either. It is rendered as one plain paragraph, as ``--help``
  prints it.
- A module constant with no doc comment of its own would show its type's docstring (a tuple's
  "Built-in immutable sequence."): it shows none.
- ``results.md`` links its raw outputs as the folder ``data/`` (set in ``linked_folders``). A
  folder is no page and no downloadable file, so MyST cannot resolve it; the link goes to a
  listing of the folder's files, which are copied beside the pages.
"""

from __future__ import annotations

import dataclasses
import html
import importlib
import inspect
import re
import shutil
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx import addnodes
from sphinx.application import Sphinx
from sphinx.transforms.post_transforms import SphinxPostTransform

_HEADING = re.compile(r"^(\s*)#{2,6}\s+(.+?)\s*$")
_TABLE_ROW = re.compile(r"^(\s*)\|.*\|\s*$")
_SEPARATOR = re.compile(r"^\s*\|[\s:|-]+\|\s*$")
#: Characters that reStructuredText or its smart quotes would read as markup in plain text
#: (``--lr`` would become an en dash and "lr", ``|TD error|`` a substitution).
_RST_INLINE = re.compile(r"([\\`*|_'\"-])")
#: The listing written into each linked folder of the output.
LISTING = "index.html"


def _cells(row: str) -> list[str]:
    return [cell.strip() for cell in row.strip().strip("|").split("|")]


def _list_table(rows: list[str], indent: str) -> list[str]:
    """A Markdown pipe table (header, separator, body rows) as a reStructuredText list-table."""
    out = [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
    for row in [rows[0], *rows[2:]]:
        for i, cell in enumerate(_cells(row)):
            # an empty cell still needs an item body: ".." is an empty comment, so the cell stays blank
            out.append(f"{indent}   {'* -' if i == 0 else '  -'} {cell or '..'}")
    return [*out, ""]


def markdown_to_rst(lines: list[str]) -> list[str]:
    """Turn the Markdown headings and pipe tables of a docstring into reStructuredText.

    Everything else is left alone: these docstrings already write code as ``code``, roles as
    :class:`X`, and lists and doctests the way both languages read them.
    """
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        heading = _HEADING.match(line)
        if heading:
            out += ["", f"{heading.group(1)}.. rubric:: {heading.group(2)}", ""]
            i += 1
            continue
        table_row = _TABLE_ROW.match(line)
        if table_row and i + 1 < len(lines) and _SEPARATOR.match(lines[i + 1]):
            end = i + 2
            while end < len(lines) and _TABLE_ROW.match(lines[end]):
                end += 1
            out += ["", *_list_table(lines[i:end], table_row.group(1))]
            i = end
            continue
        out.append(line)
        i += 1
    return out


def _option_help(name: str) -> str | None:
    """The ``--help`` of ``name`` (``module.Class.field``) when it is a field of an options
    dataclass, whose metadata carries it; else None."""
    owner_path, _, field_name = name.rpartition(".")
    module_name, _, class_name = owner_path.rpartition(".")
    try:
        owner = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError, ValueError):
        return None
    if not dataclasses.is_dataclass(owner):
        return None
    by_name = {f.name: f for f in dataclasses.fields(owner)}
    return by_name[field_name].metadata.get("help") if field_name in by_name else None


def _is_type_docstring(obj: Any, lines: list[str]) -> bool:
    """Whether ``lines`` are only the docstring of ``obj``'s type, which autodoc falls back on for a
    constant with no doc comment of its own (a tuple's "Built-in immutable sequence.")."""
    own = inspect.getdoc(type(obj)) or ""
    return bool(own) and " ".join("\n".join(lines).split()) == " ".join(own.split())


def process_docstring(app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    """autodoc's hook: fix, in place, the docstrings that are not reStructuredText.

    It runs after napoleon's, which would read an option's help text ("the env to train on: v0,
    ...") as a type and a description: the help is taken from the field itself instead.
    """
    if what in ("attribute", "data"):
        help_text = _option_help(name)
        if help_text is not None:
            lines[:] = [_RST_INLINE.sub(r"\\\1", help_text), ""]
            return
        if not isinstance(obj, type) and _is_type_docstring(obj, lines):
            lines[:] = []
            return
    if any(_HEADING.match(line) or _SEPARATOR.match(line) for line in lines):
        lines[:] = markdown_to_rst(lines)


class FolderLinks(SphinxPostTransform):
    """Point MyST links to a folder named in ``linked_folders`` at its listing in the output.

    It runs before MyST's own resolver (priority 9), which would warn that no page is there. A
    link to any other folder is left to MyST, which warns: its files would not be served.
    """

    default_priority = 5

    def run(self, **kwargs: Any) -> None:
        srcdir = Path(self.env.srcdir).resolve()
        served = {(srcdir / folder).resolve() for folder in self.config.linked_folders}
        for node in list(self.document.findall(addnodes.pending_xref)):
            target = node.get("reftarget", "")
            if node.get("reftype") != "myst" or not target.endswith("/"):
                continue
            if (srcdir / self.env.docname).parent.joinpath(target).resolve() not in served:
                continue
            reference = nodes.reference("", "", internal=True, refuri=f"{target}{LISTING}")
            reference += node[0].deepcopy() if node.children else nodes.Text(target)
            node.replace_self(reference)


def copy_linked_folders(app: Sphinx, exception: Exception | None) -> None:
    """Copy each folder of ``linked_folders`` into the HTML output, with a listing of its files."""
    if exception is not None or app.builder.format != "html":
        return
    for relative in app.config.linked_folders:
        source, target = Path(app.srcdir) / relative, Path(app.outdir) / relative
        shutil.copytree(source, target, dirs_exist_ok=True)
        entries = sorted(p.relative_to(source).as_posix() for p in source.rglob("*") if p.is_file())
        items = "\n".join(f'<li><a href="{html.escape(e)}">{html.escape(e)}</a></li>' for e in entries)
        title = html.escape(f"{app.config.project}: {relative}/")
        (target / LISTING).write_text(
            f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title></head>\n'
            f"<body><h1>{title}</h1>\n<ul>\n{items}\n</ul></body></html>\n",
            encoding="utf-8",
        )


def setup(app: Sphinx) -> dict[str, Any]:
    # folders of the source tree (relative to it) that pages link to and the site serves
    app.add_config_value("linked_folders", [], "html", list)
    app.connect("autodoc-process-docstring", process_docstring, priority=600)  # after napoleon's (500)
    app.add_post_transform(FolderLinks)
    app.connect("build-finished", copy_linked_folders)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
