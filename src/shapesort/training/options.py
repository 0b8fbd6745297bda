"""Typed settings: one dataclass field per option, with its help, type, range and choices.

Every command's options (``TrainConfig`` for training; the eval, play and plot options) are
:func:`options` dataclasses whose fields come from :func:`setting`, each with a docstring under
it, as in CleanRL's configs. From that one place come the ``--help`` text, the argparse
parser (one loop over the fields), and the checks that a value from a flag or a config file
passes, each failing with one line that names the field, the value and what was expected.
"""

from __future__ import annotations

import argparse
import ast
import collections
import inspect
import json
import math
import os
import sys
import textwrap
from collections.abc import Callable, Iterable, Sequence
from dataclasses import Field, dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

if sys.version_info >= (3, 11):
    from typing import dataclass_transform
else:  # a dependency of gymnasium and torch
    from typing_extensions import dataclass_transform

from shapesort.errors import ConfigError, KeyGivenTwice
from shapesort.rules.spec import LATEST_IDS, SUPERSEDED
from shapesort.rules.task import shown

T = TypeVar("T")

#: A range check and the words that describe it, e.g. ``(lambda v: v >= 1, ">= 1")``.
Bounds = tuple[Callable[[Any], bool], str]


def at_least(low: float) -> Bounds:
    return (lambda value: value >= low), f">= {low:g}"


#: A name that is not blank: ``--checkpoint-dir ''`` would train into the working folder.
NOT_BLANK: Bounds = ((lambda value: bool(str(value).strip())), "that is not blank")


def above(low: float) -> Bounds:
    return (lambda value: value > low), f"> {low:g}"


#: The widest integer a setting takes, in bits: a seed is any unsigned 64-bit integer (numpy's
#: SeedSequence and torch.manual_seed take them), and past that torch, numpy and the files fail.
INT_BITS = 64
SEED_BOUNDS: Bounds = (lambda value: 0 <= value < 2**INT_BITS), "in [0, 2**64 - 1]"


def between(low: float, high: float, *, open_low: bool = False, open_high: bool = False) -> Bounds:
    def check(value: float) -> bool:
        return (low < value if open_low else low <= value) and (value < high if open_high else value <= high)

    return check, f"in {'(' if open_low else '['}{_number(low)}, {_number(high)}{')' if open_high else ']'}"


def _number(x: float) -> str:
    """A bound as a reader writes it: 0.5, 4096, 1,000,000 (not 1e+06)."""
    return f"{int(x):,}" if float(x).is_integer() and abs(x) >= 1e5 else f"{x:g}"


class Choices(tuple):
    """Choices that list their values and accept ``more`` besides, unlisted: argparse and
    :func:`expected` iterate the listed ones, and ``in`` takes both (superseded env ids)."""

    more: frozenset[str]

    def __new__(cls, listed: Iterable[str], more: Iterable[str] = ()) -> Choices:
        choices = super().__new__(cls, listed)
        choices.more = frozenset(more)
        return choices

    def __contains__(self, value: object) -> bool:
        return super().__contains__(value) or value in self.more


#: An ``--env`` flag's choices: the newest version of each id, listed; the ones they superseded, taken.
ENV_CHOICES = Choices(LATEST_IDS, more=SUPERSEDED)


def setting(
    default: Any,
    type: type,
    bounds: Bounds | None = None,
    *,
    choices: Sequence[str] | None = None,
    optional: bool = False,
    fixed: bool = False,
    positional: bool = False,
    repeatable: bool = False,
    required: bool = False,
    metavar: str | None = None,
    words: Sequence[str] = (),
) -> Any:
    """A dataclass field that is also an option; its docstring, just below it, is its help.

    Args:
        default: the default value (a list default is copied per instance).
        type: ``int``, ``float``, ``str``, ``bool`` or ``Path``.
        bounds: a range check, from :func:`at_least`, :func:`above` or :func:`between`.
        choices: the allowed strings (a :class:`Choices` accepts some it does not list).
        optional: ``None`` is allowed too (``none`` on the command line).
        fixed: a resumed training run may not change it (the learner's settings).
        positional: a positional argument taking one or more values (a list).
        repeatable: a flag given once per value (a list, empty by default).
        required: a flag that must be given.
        words: strings a numeric field also takes, each meaning what its help says (``best``).
        ``type=dict`` takes a JSON object (``--env-kwargs '{"n_bins": 6}'``).
    """
    metadata = {
        "help": "",
        "type": type,
        "bounds": bounds,
        "choices": choices,
        "optional": optional,
        "fixed": fixed,
        "positional": positional,
        "repeatable": repeatable,
        "required": required,
        "metavar": metavar,
        "words": tuple(words),
    }
    if isinstance(default, (list, dict)):
        if isinstance(default, dict):
            return field(default_factory=lambda: dict(default), metadata=metadata)
        return field(default_factory=lambda: list(default), metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass_transform(field_specifiers=(field, Field, setting))
def options(cls: type[T]) -> type[T]:
    """``@dataclass``, with the docstring under each field as its help, as in CleanRL's configs.

    Every field made with :func:`setting` must have one: it is the field's ``--help``. An
    instance checks every field as it is made (:func:`check_fields`), then runs the class's own
    ``__post_init__``, if it has one, for the checks across fields.
    """
    docs = field_docs(cls)
    for name, value in vars(cls).items():
        if isinstance(value, Field):
            if name not in docs:
                raise TypeError(f"{cls.__name__}.{name}: a setting needs a docstring, its --help")
            value.metadata = MappingProxyType({**value.metadata, "help": docs[name]})
    own_check = vars(cls).get("__post_init__")

    def __post_init__(self: Any) -> None:
        check_fields(self)
        if own_check is not None:
            own_check(self)

    cls.__post_init__ = __post_init__  # type: ignore[attr-defined]
    return dataclass(cls)


def field_docs(cls: type) -> dict[str, str]:
    """The string literal under each annotated field of a class body, whitespace collapsed."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0]
    assert isinstance(body, ast.ClassDef)
    docs = {}
    for node, after in zip(body.body, body.body[1:]):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def expected(f: Field) -> str:
    """What a field accepts, in words: "a positive integer", "one of mse, huber or none"."""
    m = f.metadata
    kind, bounds = m["type"], m["bounds"]
    if m["choices"]:
        words = "one of " + ", ".join(m["choices"])
    elif kind is bool:
        words = "true or false"
    else:
        if kind is int and bounds is not None and bounds[1] == ">= 1":
            words = "a positive integer"
        else:
            words = {int: "an integer", float: "a number", str: "a string", Path: "a path", dict: "a JSON object"}[kind]
            if bounds is not None:
                words += " " + bounds[1]
        if m.get("words"):
            words += (", " if m["optional"] else " or ") + ", ".join(m["words"])
    if m["positional"]:
        words = "one or more " + words.removeprefix("a ").removeprefix("an ") + "s"
    if kind is Path:
        words += ", none of them blank" if m["positional"] else " that is not blank"
    return words + (" or none" if m["optional"] else "")


def check_value(f: Field, value: Any) -> Any:
    """``value`` as field ``f`` stores it; raises ``ConfigError`` naming the field otherwise."""
    m = f.metadata
    if m["positional"] or m.get("repeatable"):
        if not isinstance(value, (list, tuple)) or (m["positional"] and not value):
            raise ConfigError(f"{f.name}: expected {expected(f)}, got {value!r}")
        return [_check_one(f, item) for item in value]
    return _check_one(f, value)


def _plain(value: Any) -> Any:
    """``value`` with numpy's scalars and arrays as Python's (``np.int64(5)`` as 5), inside dicts
    and lists too: a notebook's values come from numpy, and a config is written as JSON."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(item) for item in value)
    return value.tolist() if type(value).__module__ == "numpy" and hasattr(value, "tolist") else value


def _check_one(f: Field, value: Any) -> Any:
    m = f.metadata
    value = _plain(value)
    if value is None and m["optional"]:
        return None
    if isinstance(value, str) and value in m.get("words", ()):
        return value
    kind = m["type"]
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        # an int of any size is exact; a float must be a finite whole number (1e999 is inf)
        ok = number and (isinstance(value, int) or (math.isfinite(value) and float(value).is_integer()))
        value = int(value) if ok else value
        ok = ok and value.bit_length() <= INT_BITS
    elif kind is float:
        ok = number and _finite(value)  # inf and nan pass every bound, then poison the run
        value = float(value) if ok else value
    elif kind is Path:
        # Path("") is the working folder: a blank path is a slip, never a way to name it
        ok = isinstance(value, Path) or (isinstance(value, str) and bool(value.strip()))
        value = Path(value) if ok else value
    elif kind is dict:
        ok = isinstance(value, dict) and all(isinstance(k, str) for k in value)
    else:  # a string; a path where one is given (TrainConfig(checkpoint_dir=result.checkpoint_dir))
        value = os.fspath(value) if isinstance(value, os.PathLike) else value
        ok = isinstance(value, str)
    ok = ok and (not m["choices"] or value in m["choices"])
    ok = ok and (m["bounds"] is None or m["bounds"][0](value))
    if not ok:
        raise ConfigError(f"{f.name}: expected {expected(f)}, got {shortened(value)}")
    return value


def _finite(value: float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int too large for a float
        return False


def shortened(value: Any) -> str:
    """``repr(value)``, cut to fit an error line (a 400-digit integer would fill a screen),
    keeping both ends of it; :func:`~shapesort.rules.task.shown` for what has no decimal repr."""
    try:
        text = repr(value)
    except ValueError:  # an int past Python's 4300-digit limit for str()
        return shown(value)
    return text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"


def check_fields(obj: Any) -> None:
    """Check (and normalize: ints to floats, strings to paths) every field of a dataclass."""
    for f in fields(obj):
        setattr(obj, f.name, check_value(f, getattr(obj, f.name)))


def field_default(f: Field) -> Any:
    """A field's default value (a fresh copy for a dict or list)."""
    return f.default_factory() if callable(f.default_factory) else f.default


_BOOL_WORDS = {"true": True, "false": False, "1": True, "0": False, "yes": True, "no": False}


def flag_of(name: str) -> str:
    """The command-line flag of a setting: ``--eps-decay`` for ``eps_decay``."""
    return "--" + name.replace("_", "-")


def json_object(text: str) -> Any:
    """``json.loads``, refusing a key given twice (``KeyGivenTwice``, a ValueError as any bad JSON)."""

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        twice = sorted(key for key, n in collections.Counter(key for key, _ in items).items() if n > 1)
        if twice:
            raise KeyGivenTwice(f"the key {twice[0]!r} is given twice")
        return dict(items)

    return json.loads(text, object_pairs_hook=pairs)


def flag_parser(f: Field) -> Callable[[str], Any]:
    """argparse's ``type=`` for field ``f``: text in, a checked value out."""
    kind = f.metadata["type"]

    def parse(text: str) -> Any:
        value: Any = text
        if f.metadata["optional"] and text.lower() in ("none", "off"):
            return None
        if text in f.metadata.get("words", ()):
            return text
        try:
            if kind is dict:
                value = json_object(text)
            elif kind is int:
                value = int(text)
            elif kind is float:
                value = float(text)
            elif kind is bool:  # argparse gives bools --flag/--no-flag; a sweep's --param gives text
                value = _BOOL_WORDS.get(text.lower(), text)
            return _check_one(f, value)
        except (ValueError, ConfigError) as err:  # json.JSONDecodeError is a ValueError
            why = f": {err}" if isinstance(err, KeyGivenTwice) else ""
            raise argparse.ArgumentTypeError(f"expected {expected(f)}, got {shortened(text)}{why}") from None

    return parse


def add_options(parser: argparse.ArgumentParser, options: type, *, notes: dict[str, str] | None = None) -> None:
    """Add one argument per field of the dataclass ``options``; the field's help is the --help.

    ``notes`` adds a remark to a field's help (the paper preset's value, say). Arguments not
    given are left out of the parsed namespace (``argument_default=SUPPRESS``), so a caller
    knows what the user set.
    """
    notes = notes or {}
    for f in fields(options):
        m = f.metadata
        default = field_default(f)
        help_text = m["help"] + (f" ({notes[f.name]})" if f.name in notes else "")
        if m["positional"]:
            parser.add_argument(f.name, nargs="+", type=flag_parser(f), metavar=m["metavar"], help=help_text)
            continue
        flag = flag_of(f.name)
        if m.get("required"):
            parser.add_argument(flag, type=flag_parser(f), required=True, metavar=m["metavar"], help=help_text)
            continue
        if m.get("repeatable"):
            help_text += " (repeatable)"
            parser.add_argument(
                flag,
                type=flag_parser(f),
                action="append",
                default=argparse.SUPPRESS,
                metavar=m["metavar"],
                help=help_text,
            )
            continue
        help_text += f" [default: {'none' if default is None else default}]"
        if m["type"] is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS, help=help_text)
        elif m["choices"] and not m["optional"]:
            parser.add_argument(flag, choices=m["choices"], default=argparse.SUPPRESS, help=help_text)
        else:
            parser.add_argument(
                flag,
                type=flag_parser(f),
                default=argparse.SUPPRESS,
                metavar=m["metavar"] or _METAVARS[m["type"]],
                help=help_text,
            )


_METAVARS = {int: "N", float: "X", str: "TEXT", Path: "PATH", dict: "JSON"}


def parse_options(options: type, parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> tuple[Any, set[str]]:
    """Parse ``argv`` into an instance of ``options``; also returns the names the user set."""
    args = vars(parser.parse_args(argv))
    names = {f.name for f in fields(options)}
    given = {k: v for k, v in args.items() if k in names}
    try:
        return options(**given), set(given)
    except ConfigError as err:  # a cross-field check (each value alone was checked by argparse)
        parser.error(str(err))
