"""Settings as text: ``--seeds``, and ``--set KEY=VALUE`` / ``--sweep KEY=V1,V2,...`` parsed by
the type of the :class:`~cvq.paper.experiment.Args` field (``cvq study`` and ``cvq reproduce``
share this parser; the values' ranges are checked by :func:`cvq.paper.experiment.check`)."""
from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any, Dict, List, Sequence, Tuple, get_args, get_origin

from cvq.paper.args import MAX_SEED, Args, choices, field_types, strip_optional

__all__ = ["StudyError", "MAX_STUDY_SEEDS", "RUN_FIELDS", "REPRODUCE_FIELDS", "parse_seeds", "check_seeds", "parse_setting",
           "parse_settings", "parse_sweep", "check_key", "coerce", "fmt_value", "settings_help"]


class StudyError(ValueError):
    """Bad input to a study (seeds, settings, folder, Ray): a one-line message, nothing written."""


RUN_FIELDS = {"seed": "--seeds", "out": "--out", "workers": "--workers (the study's, one process per run)",
              "progress": "the study's progress bar", "figures": "--figures"}
"""Args fields the study sets for every run, not settable with --set/--sweep (who owns each)."""
REPRODUCE_FIELDS = {"seed": "--seed", "out": "--out", "workers": "--workers", "progress": "--no-progress",
                    "task": "--task"}
"""Args fields ``cvq reproduce`` sets with its own options."""


#: the most seeds one study takes (each is a run of minutes); a larger study is several studies
MAX_STUDY_SEEDS = 10_000


def parse_seeds(text: str) -> List[int]:
    """``"0-19"``, ``"3"``, ``"0,2,5"`` or ``"0-4,10-14"`` as a list of distinct seeds in order;
    at most :data:`MAX_STUDY_SEEDS`, counted from the ranges before any list is made."""
    parts = [_seed_range(text, part.strip()) for part in str(text).split(",")]
    count = sum(b - a + 1 for a, b in parts)
    if count > MAX_STUDY_SEEDS:
        raise StudyError(f"--seeds {text}: {count} seeds; a study takes at most {MAX_STUDY_SEEDS} "
                         f"(split it into several studies)")
    return check_seeds([s for a, b in parts for s in range(a, b + 1)], f"--seeds {text}")


def check_seeds(seeds: Sequence[int], where: str = "seeds") -> List[int]:
    """``seeds`` as a list, if they are distinct integers in [0, 2^31-1], at most
    :data:`MAX_STUDY_SEEDS` of them; else StudyError."""
    if len(seeds) > MAX_STUDY_SEEDS:
        raise StudyError(f"{where}: {len(seeds)} seeds; a study takes at most {MAX_STUDY_SEEDS}")
    seen: set = set()
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= MAX_SEED:
            raise StudyError(f"{where}: seeds are integers from 0 to 2^31-1, got {s!r}")
        if s in seen:
            raise StudyError(f"{where}: seed {s} appears twice")
        seen.add(s)
    if not seen:
        raise StudyError(f"{where}: no seeds given")
    return list(seeds)


def _seed_range(text: str, part: str) -> Tuple[int, int]:
    if part.startswith("-"):
        raise StudyError(f"--seeds {text}: seeds are non-negative integers, got {part!r}")
    lo, sep, hi = part.partition("-")
    if not lo.isdigit() or (sep and not hi.isdigit()):
        raise StudyError(f"--seeds {text}: {part!r} is neither a seed nor a range such as 0-19")
    a, b = int(lo), int(hi) if sep else int(lo)
    if b < a:
        raise StudyError(f"--seeds {text}: the range {part} runs backwards (write {b}-{a})")
    if b > MAX_SEED:
        raise StudyError(f"--seeds {text}: seeds are integers from 0 to 2^31-1, got {b}")
    return a, b


def check_key(key: str, where: str, owned: Dict[str, str] = RUN_FIELDS, command: str = "study") -> Any:
    types = field_types()
    if key in owned:
        by = "the study" if command == "study" else f"cvq {command}"
        raise StudyError(f"{where}: {key} is set by {by} ({owned[key]}), not by a setting")
    if key not in types:
        close = difflib.get_close_matches(key, list(types), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise StudyError(f"{where}: unknown setting {key!r}{hint}; settings are the fields of "
                         f"cvq.paper.experiment.Args, listed by `cvq {command} --help`")
    return types[key]


def _split_key(text: str, flag: str) -> Tuple[str, str]:
    key, sep, value = str(text).partition("=")
    if not sep or not key.strip() or not value.strip():
        raise StudyError(f"{flag} {text}: expected KEY=VALUE")
    return key.strip(), value.strip()


def parse_setting(text: str, owned: Dict[str, str] = RUN_FIELDS, command: str = "study") -> Tuple[str, Any]:
    """``"KEY=VALUE"`` (a ``--set``) as ``(key, value)``, the value of the Args field's type.
    ``owned``: the fields the command sets itself (``cvq study``'s by default; ``cvq reproduce``
    passes :data:`REPRODUCE_FIELDS`), refused with the option that sets each."""
    key, value = _split_key(text, "--set")
    hint = check_key(key, f"--set {text}", owned, command)
    return key, coerce(key, value, hint, f"--set {text}")


def parse_settings(texts: Sequence[str], owned: Dict[str, str] = RUN_FIELDS,
                   command: str = "study") -> Dict[str, Any]:
    """Every ``--set`` as one dict; a key given twice is a StudyError."""
    settings: Dict[str, Any] = {}
    for text in texts:
        key, value = parse_setting(text, owned, command)
        if key in settings:
            raise StudyError(f"--set {text}: {key} is set twice")
        settings[key] = value
    return settings


def parse_sweep(text: str) -> Tuple[str, List[Any]]:
    """``"KEY=V1,V2,..."`` (a ``--sweep``) as ``(key, [values])``; tuples in parentheses."""
    key, value = _split_key(text, "--sweep")
    where = f"--sweep {text}"
    hint = check_key(key, where)
    parts = _top_level_split(value)
    if _tuple_arity(hint) and not all(p.strip().startswith(("(", "[")) for p in parts):
        n = _tuple_arity(hint)
        raise StudyError(f"{where}: {key} takes {n} numbers per value: put each value in parentheses, "
                         f"e.g. --sweep {key}=({','.join(['9'] * n)}),({','.join(['11'] * n)})")
    values = [coerce(key, p, hint, where) for p in parts]
    for i, v in enumerate(values):
        if v in values[:i]:
            raise StudyError(f"{where}: the value {fmt_value(v)} appears twice")
    return key, values


def _top_level_split(text: str) -> List[str]:
    """Split on the commas outside parentheses and brackets."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p.strip() for p in parts]


def _tuple_arity(hint: Any) -> int:
    hint = strip_optional(hint)[0]
    if get_origin(hint) is tuple:
        types = get_args(hint)
        return 2 if len(types) == 2 and types[1] is Ellipsis else len(types)
    return 0


def coerce(key: str, text: str, hint: Any, where: str = "") -> Any:
    """The text of a setting as a value of type ``hint`` (a field type of Args), or StudyError."""
    where = where or f"{key}={text}"
    text = text.strip()
    inner, optional = strip_optional(hint)
    if optional and text.lower() in ("none", "null"):
        return None
    if get_origin(inner) is tuple:
        items = [t for t in _top_level_split(text.strip("()[] ")) if t]
        types = get_args(inner)
        if len(types) == 2 and types[1] is Ellipsis:  # Tuple[T, ...]: as many as given
            types = (types[0],) * max(len(items), 1)
        if len(items) != len(types):
            raise StudyError(f"{where}: {key} takes {len(types)} values such as "
                             f"{key}={','.join(['1'] * len(types))}, got {text!r}")
        return tuple(_scalar(key, t, ty, where) for t, ty in zip(items, types))
    return _scalar(key, text, inner, where)


def _scalar(key: str, text: str, ty: Any, where: str) -> Any:
    text = text.strip().strip("'\"") if ty is str else text.strip()
    if ty is bool:
        low = text.lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise StudyError(f"{where}: {key} must be true or false, got {text!r}")
    if ty is int:
        try:
            return int(text)
        except ValueError:
            raise StudyError(f"{where}: {key} must be an integer, got {text!r}") from None
    if ty is float:
        try:
            v = float(text)
        except ValueError:
            raise StudyError(f"{where}: {key} must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise StudyError(f"{where}: {key} must be a finite number, got {text!r}")
        return v
    allowed = choices(ty)
    if allowed is not None:
        text = text.strip("'\"")
        if text not in allowed:
            raise StudyError(f"{where}: {key} must be one of {', '.join(allowed)}, got {text!r}")
        return text
    if ty is str:
        return text
    raise StudyError(f"{where}: {key} (of type {ty}) cannot be set from the command line")  # pragma: no cover


def fmt_value(v: Any) -> str:
    if isinstance(v, (tuple, list)):
        return "x".join(fmt_value(x) for x in v)
    return str(v)


def settings_help(owned: Dict[str, str] = RUN_FIELDS) -> str:
    """One line per settable field of Args: name, type and default (for ``--help``)."""
    types = field_types()
    lines = []
    for f in dataclasses.fields(Args):
        if f.name in owned:
            continue
        allowed = choices(types[f.name])
        ty = ("one of " + "|".join(allowed) if allowed else
              str(types[f.name]).replace("typing.", "").replace("<class '", "").replace("'>", ""))
        lines.append(f"  {f.name} ({ty}, default {f.default!r})")
    return "\n".join(lines)
