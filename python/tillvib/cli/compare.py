"""``tillvib compare A.toml [B.toml]``: a paired comparison (:func:`tillvib.compare`) of
two campaigns over the same runs of the same seed.

Two campaign files are the two sides. One file is both sides, told apart by override
pairs ``a,b``: ``--speed 2.0,3.33`` (m/s), ``--speed-kmh 8,12``, ``--duration``,
``--tolerance``, ``--dt``, ``--model linear,nonlinear``, ``--field C,D`` (ISO 8608
classes over the default band) and ``--set PATH=a,b`` for any implement parameter
(docs/model.md §2.6 paths, e.g. ``--set l_ab=0.40,0.42``, repeatable). Pairs apply to
two files too (the first value to A, the second to B). ``--runs`` and ``--seed`` set
both sides; without them the files' values must agree. Prints the report; ``--json
FILE`` writes :meth:`tillvib.Comparison.to_dict`. A file's ``checkpoint`` and
``shard_size`` are not used."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from tillvib._core import TillvibError
from tillvib.cli.outputs import output_file
from tillvib.compare import SETTINGS, compare
from tillvib.config import Campaign, load_campaign
from tillvib.errors import invalid, located
from tillvib.field import as_field
from tillvib.files import atomic_write
from tillvib.paths import with_params

#: Override pairs of campaign settings: option → (setting, kind).
_PAIRS = {
    "speed": ("speed", float),
    "speed_kmh": ("speed", float),
    "duration": ("duration", float),
    "tolerance": ("tolerance", float),
    "dt": ("dt", float),
    "model": ("model", str),
    "field": ("field", str),
}


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "compare",
        help="compare two campaigns over the same runs (paired differences)",
        description=__doc__,
    )
    p.add_argument("config", type=Path, help="campaign TOML of side A (and of B without B.toml)")
    p.add_argument("other", type=Path, nargs="?", help="campaign TOML of side B")
    for name in _PAIRS:
        p.add_argument(f"--{name.replace('_', '-')}", metavar="A,B", help="override pair")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=A,B",
        help="an implement parameter pair, e.g. l_ab=0.40,0.42 (repeatable)",
    )
    p.add_argument("--runs", type=int, help="runs of both sides (overrides the files)")
    p.add_argument("--seed", type=int, help="seed of both sides (overrides the files)")
    p.add_argument("--figures", metavar="NAME,...", help="report only these figures")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the comparison as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def _pair(option: str, text: str, kind: type) -> tuple[Any, Any]:
    parts = [t.strip() for t in text.split(",")]
    fix = f"give two values A,B, e.g. {option} 2.0,3.33"
    if len(parts) != 2 or not all(parts):
        raise invalid(option, text, fix)
    if kind is str:
        return parts[0], parts[1]
    try:
        values = tuple(float(t) for t in parts)
    except ValueError:
        raise invalid(option, text, fix) from None
    if not all(math.isfinite(v) for v in values):
        raise invalid(option, text, "both values must be finite numbers")
    return values[0], values[1]


def _sides(args: argparse.Namespace, campaign: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """Each side's settings that the override pairs change."""

    a: dict[str, Any] = {}
    b: dict[str, Any] = {}
    for name, (setting, kind) in _PAIRS.items():
        text = getattr(args, name)
        if text is None:
            continue
        option = f"--{name.replace('_', '-')}"
        va, vb = _pair(option, text, kind)
        if name == "speed_kmh":
            if args.speed is not None:
                raise invalid("--speed-kmh", text, "give --speed (m/s) or --speed-kmh, not both")
            va, vb = va / 3.6, vb / 3.6
        if setting == "field":
            va, vb = as_field(va, parameter=option), as_field(vb, parameter=option)
        a[setting], b[setting] = va, vb
    paths_a: dict[str, float] = {}
    paths_b: dict[str, float] = {}
    for item in args.set:
        path, sep, values = item.partition("=")
        if not sep or not path.strip():
            raise invalid("--set", item, "give PATH=A,B, e.g. --set l_ab=0.40,0.42")
        paths_a[path.strip()], paths_b[path.strip()] = _pair(f"--set {path}=", values, float)
    if paths_a:
        a["implement"] = with_params(a.get("implement", campaign[0].implement), paths_a)
        b["implement"] = with_params(b.get("implement", campaign[1].implement), paths_b)
    return a, b


def handler(args: argparse.Namespace) -> int:
    json_path = output_file(args.json, "--json") if args.json else None
    first = load_campaign(args.config)
    second = load_campaign(args.other) if args.other else first
    a, b = _sides(args, (first, second))
    if args.other is None and not a:
        raise invalid(
            "other",
            None,
            "one campaign file compares with itself: give a second file B.toml or an "
            "override pair such as --speed 2.0,3.33 or --set l_ab=0.40,0.42",
        )

    def settings(c: Campaign, changed: dict[str, Any]) -> dict[str, Any]:
        s: dict[str, Any] = {k: getattr(c, k) for k in SETTINGS}
        s.update(
            runs=c.runs if args.runs is None else args.runs,
            seed=c.seed if args.seed is None else args.seed,
        )
        s.update(changed)
        return s

    figures = None if args.figures is None else [f.strip() for f in args.figures.split(",")]
    try:
        result = compare(
            settings(first, a),
            settings(second, b),
            figures=figures,
            progress=not args.no_progress,
        )
    except TillvibError as err:
        parameter = getattr(err, "parameter", None)
        if args.other is not None and parameter in ("a.runs", "a.seed", "b.runs", "b.seed"):
            side, key = parameter.split(".")
            path = args.config if side == "a" else args.other
            raise located(err, path, None, key=f"campaign.{key}") from None
        raise
    print(result.summary())
    if json_path is not None:
        text = (json.dumps(result.to_dict(), indent=2, default=_plain) + "\n").encode()
        atomic_write(json_path, lambda fh: fh.write(text), parameter="--json", what="the JSON")
        print(f"\nwrote {json_path}")
    return 0


def _plain(value: Any) -> Any:
    """JSON for what json does not know (numpy scalars, paths)."""
    if hasattr(value, "item"):
        return value.item()
    return str(value)
