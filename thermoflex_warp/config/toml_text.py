"""TOML text in and out for cases: ``KEY=VALUE`` parsing (``--set``, ``--param``) and a
small TOML writer for plain data (dict, list, str, int, float, bool)."""
from __future__ import annotations

import math
import re

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..errors import CaseError

__all__ = ["tomllib", "parse_value", "parse_set", "parse_param", "split_values", "dumps",
           "DOTTED_KEY"]

DOTTED_KEY = re.compile(r"[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*\Z")
_EXAMPLE = "KEY=VALUE, e.g. plate.0.thickness=0.003"


_TOML_OPENERS = ("[", "{", '"', "'")


def parse_value(text: str, key: str = "value"):
    """A VALUE as TOML (``tomllib.loads("v = " + VALUE)["v"]``); if it is not TOML, the
    bare string (so ``shadow=cylindrical`` works), except text that opens like a TOML array,
    inline table or quoted string (``[8,``, ``{a = 1``, ``"x``): that is a typing error, refused
    with :class:`CaseError` at ``key``."""
    text = text.strip()
    try:
        data = tomllib.loads("v = " + text)
    except (ValueError, TypeError) as exc:
        if text.startswith(_TOML_OPENERS):
            raise CaseError(key, text, "not valid TOML",
                            "a TOML value, e.g. [16, 8], \"text\", {a = 1}",
                            detail=f"not valid TOML ({exc}); allowed: a TOML value, e.g. "
                                   "[16, 8], \"text\" (or a bare word)") from None
        return text
    if list(data) != ["v"]:
        if text.startswith(_TOML_OPENERS):
            raise CaseError(key, text, "not one TOML value", "a TOML value, e.g. [16, 8]")
        return text
    return data["v"]


def _split_key(text, what):
    if not isinstance(text, str) or "=" not in text:
        raise CaseError(str(text), reason=f"not a {what}",
                        detail=f"not a {what} (expected {_EXAMPLE})")
    key, value = text.split("=", 1)
    key = key.strip()
    if not DOTTED_KEY.match(key):
        raise CaseError(key or text, reason="not a dotted key",
                        detail=f"not a dotted key in {text!r} (expected {_EXAMPLE})")
    return key, value


def parse_set(text: str) -> tuple[str, object]:
    """``"plate.0.thickness=0.003"`` -> ``("plate.0.thickness", 0.003)``."""
    key, value = _split_key(text, "KEY=VALUE setting")
    return key, parse_value(value, key)


def split_values(text: str) -> list[str]:
    """Split on commas outside [], {} and quoted strings."""
    parts, buf, depth, quote, i = [], [], 0, None, 0
    while i < len(text):
        ch = text[i]
        if quote:
            if ch == "\\" and quote == '"' and i + 1 < len(text):
                buf.append(text[i:i + 2])
                i += 2
                continue
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth = max(depth - 1, 0)
        elif ch == "," and depth == 0:
            parts.append("".join(buf))
            buf = []
            i += 1
            continue
        buf.append(ch)
        i += 1
    parts.append("".join(buf))
    return parts


def parse_param(text: str) -> tuple[str, list]:
    """``"damping.rayleigh_stiffness=0,1e-4,1e-3"`` -> ``(key, [0, 1e-4, 1e-3])``."""
    key, value = _split_key(text, "KEY=V1,V2,... parameter")
    pieces = split_values(value)
    if any(not p.strip() for p in pieces):
        raise CaseError(key, value.strip(), "empty value in the list",
                        "comma-separated values, e.g. 0,1e-4,1e-3")
    return key, [parse_value(p, key) for p in pieces]


# --------------------------------------------------------------------------- writer
_BARE = re.compile(r"[A-Za-z0-9_-]+\Z")
_ESCAPES = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r",
            '"': '\\"', "\\": "\\\\"}


def _string(s: str) -> str:
    out = []
    for ch in s:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(k) -> str:
    k = str(k)
    return k if _BARE.match(k) else _string(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _is_array_of_tables(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _table(lines, path, table, array_item=False):
    plain = [(k, v) for k, v in table.items()
             if not isinstance(v, dict) and not _is_array_of_tables(v)]
    subs = [(k, v) for k, v in table.items()
            if isinstance(v, dict) or _is_array_of_tables(v)]
    if path and (array_item or plain or not subs):
        if lines:
            lines.append("")
        header = ".".join(_key(p) for p in path)
        lines.append(f"[[{header}]]" if array_item else f"[{header}]")
    for k, v in plain:
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in subs:
        if isinstance(v, dict):
            _table(lines, path + (k,), v)
        else:
            for item in v:
                _table(lines, path + (k,), item, array_item=True)


def dumps(data: dict) -> str:
    """TOML text of plain data: tables as sections, lists of tables as ``[[arrays]]``."""
    lines: list[str] = []
    _table(lines, (), data)
    return "\n".join(lines) + "\n"
