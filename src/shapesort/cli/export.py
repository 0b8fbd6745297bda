"""``shapesort-export``: write a trained greedy policy as an ONNX graph, checked with onnxruntime."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from shapesort.cli import collector_paused, parser, print_json, run
from shapesort.training.options import add_options, options, parse_options, setting

if TYPE_CHECKING:
    from shapesort.tools.export import ExportResult

PROG = "shapesort-export"


@options
class ExportOptions:
    """The options of shapesort-export; the docstring under each is its --help."""

    model: Path = setting(Path("checkpoints"), Path, metavar="PATH")
    """a model or checkpoint file, or a run folder: its model.pt, else best.pt, else checkpoint.pt"""
    out: Path | None = setting(None, Path, optional=True, metavar="FILE")
    """the .onnx file to write (required); written only once onnxruntime's actions equal the torch
    policy's on 4096 observations of the model's env"""
    json: bool = setting(False, bool)
    """print exactly one JSON object (the file written and its inputs and outputs) on stdout"""


def build_parser() -> argparse.ArgumentParser:
    p = parser(
        PROG,
        "Export a trained greedy policy to ONNX (input obs; outputs q_values and action, or a SAC model's "
        'action) for a controller that runs it without PyTorch. Needs pip install -e ".[export]".',
    )
    add_options(p, ExportOptions)
    return p


def format_report(result: ExportResult) -> str:
    shape = ", ".join(str(d) for d in result.input_shape)
    if result.output_names == ["action"]:  # SAC's actor
        outputs = f"outputs: action float32 [batch, {result.n_actions}] (the squashed mean: move, drop)"
        check = f"within {result.max_q_difference:.2g} of the torch policy's"
    else:
        outputs = f"outputs: q_values float32 [batch, {result.n_actions}], action int64 [batch] (the argmax)"
        check = f"equal the torch policy's (Q-values within {result.max_q_difference:.2g})"
    return "\n".join(
        [
            f"wrote {result.out} ({result.size_bytes} bytes) from {result.model}",
            f"env: {result.env_id}",
            f"input: {result.input_name} float32 [{shape}]",
            outputs,
            f"check: onnxruntime's actions {check} on {result.checked} observations",
        ]
    )


def _export(opts: ExportOptions) -> int:
    from shapesort.errors import ConfigError

    with collector_paused():
        from shapesort.tools.export import check_out_path, export_policy, require_onnx

    if opts.out is None:
        raise ConfigError("--out FILE is required: the .onnx file to write")
    check_out_path(opts.out)  # before the model is read: a bad path or a missing package fails at once
    require_onnx()
    from shapesort.evaluate import find_model

    model, note = find_model(opts.model)
    if note is not None:
        print(note.replace("evaluating", "exporting", 1), file=sys.stderr)
    result = export_policy(model, opts.out)
    if opts.json:
        print_json(result.summary())
    else:
        print(format_report(result))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    opts, _ = parse_options(ExportOptions, build_parser(), argv)
    return run(PROG, lambda: _export(opts))
