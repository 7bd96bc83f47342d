"""Write docs/config.md, the config reference, from the config dataclasses and their field docstrings.

The project documents each field with a string literal right after it. Python keeps no such
string at runtime, so the docstrings are read from the source with ``ast``; the types and the
defaults come from the dataclasses themselves, so the page says what the code does.
``tests/test_docs_config.py`` regenerates the page and fails when the committed one differs::

    python -m tether.docs_config            # rewrite docs/config.md
    python -m tether.docs_config --check    # exit 1 if it is out of date
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import sys
import types
import typing
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "config.md"
REGENERATE = "python -m tether.docs_config"

HEADER = f"""# Config reference

Every key of a run's YAML file, with its type, its default and what it means. A key is written
dotted here (`training.stop_when.validation_success`) and nested in YAML; `--set KEY=VALUE`
takes the dotted form. Unknown keys and bad values are refused with the dotted key and the
allowed values. The defaults are the paper's ([task.md](task.md#the-learners)); the recipes in
`configs/` override a few ([training.md](training.md)). A file may start from another:
`extends: FILE` (relative to the file; its base may extend another in turn) reads FILE first and
merges the file's keys over it, a mapping key by key and anything else replacing the base's
value. `configs/base/` holds the paper's run and the fast recipes' common part; each file in
`configs/` holds only what it changes.

This page is generated from the config dataclasses and their field docstrings
(`learner/config.py`, `protocol/world.py`, `learner/replay.py`, `learner/dqn.py`,
`learner/td3.py`): do not edit it by hand, run `{REGENERATE}`.
`tests/test_docs_config.py` fails when it is out of date.
"""


def field_docstrings(cls: type) -> dict[str, str]:
    """Field name -> the string literal that follows its annotation, for ``cls`` and its bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        source = Path(inspect.getsourcefile(klass)).read_text(encoding="utf-8")
        node = next(n for n in ast.walk(ast.parse(source))
                    if isinstance(n, ast.ClassDef) and n.name == klass.__name__)
        body = node.body
        for stmt, after in zip(body, body[1:] + [None], strict=True):
            if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[stmt.target.id] = " ".join(after.value.value.split())
    return docs


def type_name(hint: Any) -> str:
    """A type as a YAML writer reads it: literals as their values, tuples as lists."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        return " \\| ".join(str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " \\| ".join("null" if a is type(None) else type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {type_name(args[0])}"
        return "[" + ", ".join(type_name(a) for a in args) + "]"
    if origin is dict:
        return "mapping"
    if dataclasses.is_dataclass(hint):
        return "section"
    names = {bool: "bool", int: "int", float: "float", str: "str"}
    return names.get(hint, getattr(hint, "__name__", str(hint)))


def yaml_value(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {yaml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, int):
        return f"{value:_}".replace("_", ",") if abs(value) >= 10_000 else str(value)
    return str(value)


def default_of(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return dataclasses.MISSING


def rows(cls: type, prefix: str, settings: dict[str, Any] | None = None) -> list[tuple[str, str, str, str]]:
    """(key, type, default, meaning) of every field of ``cls``, its own before its bases' (the
    algorithm's keys before the replay settings it shares), nested sections after the rest."""
    hints = typing.get_type_hints(cls)
    docs = field_docstrings(cls)
    out: list[tuple[str, str, str, str]] = []
    nested: list[tuple[str, type]] = []
    own = cls.__dict__.get("__annotations__", {})
    for field in sorted(dataclasses.fields(cls), key=lambda f: f.name not in own):
        key, hint = f"{prefix}{field.name}", hints[field.name]
        default = (settings or {}).get(field.name, default_of(field))
        section = next((a for a in (hint, *typing.get_args(hint)) if dataclasses.is_dataclass(a)), None)
        doc = docs.get(field.name) or (section and first_line(section.__doc__)) or "—"
        if section is not None:
            nested.append((key, section))
            shown = "null" if default is None else "(section)"
        else:
            shown = "(required)" if default is dataclasses.MISSING else f"`{yaml_value(default)}`"
        out.append((f"`{key}`", type_name(hint), shown, doc.replace("|", "\\|")))
    for key, section in nested:
        out.extend(rows(section, f"{key}."))
    return out


def first_line(text: str | None) -> str:
    return " ".join((text or "").strip().split("\n\n")[0].split())


def table(entries: list[tuple[str, str, str, str]]) -> str:
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    lines += [f"| {k} | {t} | {d} | {m} |" for k, t, d, m in entries]
    return "\n".join(lines)


def render() -> str:
    """The whole page."""
    from learner.config import ExperimentConfig
    from learner.dqn import DQNConfig
    from learner.registry import REGISTERED
    from learner.td3 import TD3Config

    fixed = {name: registration.defining for name, registration in REGISTERED.items()}
    run = first_line(ExperimentConfig.__doc__)
    parts = [HEADER, f"## The run\n\n{run}\n\n" + table(rows(ExperimentConfig, ""))]
    for title, cls, names in (("DQN and DDQN", DQNConfig, ("dqn", "ddqn")),
                              ("DDPG and TD3", TD3Config, ("td3", "ddpg"))):
        fixes = "; ".join(f"`policy: {n}` means "
                          + ", ".join(f"`{k}: {yaml_value(v)}`" for k, v in fixed[n].items())
                          for n in names if fixed[n])
        parts.append(f"## `algorithm` for {title} (`{cls.__name__}`)\n\n"
                     f"{first_line(cls.__doc__)} Any of these under `algorithm:`; {fixes}, and a config "
                     "that says otherwise is refused.\n\n" + table(rows(cls, "algorithm.")))
    return "\n\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tether.docs_config",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/config.md is out of date")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = PAGE.read_text(encoding="utf-8") if PAGE.exists() else ""
        if current != text:
            print(f"docs/config.md is out of date: run `{REGENERATE}`", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(text, encoding="utf-8")
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
