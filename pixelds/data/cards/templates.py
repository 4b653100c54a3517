"""The card templates' tiny language: ``{{name}}`` placeholders and ``{{> file.md}}`` includes.

Templates use a deliberately tiny syntax (``{{name}}`` and ``{{> file.md}}``, see
``datasets_cards/README.md``) with one rule that ``string.Template`` and Jinja defaults lack: a
placeholder without a value is an error, never an empty string or a literal ``{{name}}`` on the Hub.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

from pixelds.errors import PixeldsError

# Shipped inside the package; the repo root's datasets_cards/ is a link to this folder.
TEMPLATES_DIR = Path(__file__).resolve().parent / "templates"

_TAG_RE = re.compile(r"\{\{(.*?)\}\}", re.DOTALL)
_NAME_RE = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*")
_INCLUDE_RE = re.compile(r"\s*>\s*([A-Za-z0-9_.\-]+\.md)\s*")
_MAX_INCLUDE_DEPTH = 8


class TemplateError(PixeldsError):
    """A template refers to a value or file that does not exist, or is malformed."""


# ----------------------------------------------------------------------------- the renderer
def fill_placeholders(text: str, values: Mapping[str, object], source: str = "template") -> str:
    """Replace every ``{{name}}`` in ``text``; raise :class:`TemplateError` on any missing value.

    Substituted values are not scanned again, so a value may contain braces. Any ``{{`` or ``}}``
    that is not a well-formed placeholder (an include left unexpanded, a typo) is also an error.
    """
    pieces: list[str] = []
    missing: list[str] = []
    pos = 0
    for m in _TAG_RE.finditer(text):
        literal = text[pos : m.start()]
        _check_literal(literal, source)
        pieces.append(literal)
        name = _NAME_RE.fullmatch(m.group(1))
        if name is None:
            raise TemplateError(f"{source}: malformed placeholder {m.group(0)!r}")
        key = name.group(1)
        if values.get(key) is None:
            missing.append(key)
        else:
            pieces.append(str(values[key]))
        pos = m.end()
    _check_literal(text[pos:], source)
    pieces.append(text[pos:])
    if missing:
        raise TemplateError(f"{source}: no value for placeholder(s) {', '.join(sorted(set(missing)))}")
    return "".join(pieces)


def _check_literal(chunk: str, source: str) -> None:
    if "{{" in chunk or "}}" in chunk:
        raise TemplateError(f"{source}: unbalanced '{{{{' or '}}}}' near {chunk.strip()[:40]!r}")


def expand_includes(name: str, templates_dir: Path = TEMPLATES_DIR, _stack: tuple[str, ...] = ()) -> str:
    """The text of template ``name`` with every ``{{> file.md}}`` replaced by that file, recursively."""
    if name in _stack:
        raise TemplateError(f"include loop: {' -> '.join((*_stack, name))}")
    if len(_stack) >= _MAX_INCLUDE_DEPTH:
        raise TemplateError(f"includes nested deeper than {_MAX_INCLUDE_DEPTH}: {' -> '.join(_stack)}")
    path = Path(templates_dir) / name
    if Path(name).name != name or not path.is_file():
        raise TemplateError(f"no card template {name!r} in {templates_dir}")
    text = path.read_text(encoding="utf-8")

    def include(m: re.Match) -> str:
        inc = _INCLUDE_RE.fullmatch(m.group(1))
        if inc is None:
            return m.group(0)  # a placeholder: left for fill_placeholders
        return expand_includes(inc.group(1), templates_dir, (*_stack, name)).rstrip("\n")

    return _TAG_RE.sub(include, text)


def render_template(name: str, values: Mapping[str, object], templates_dir: Path = TEMPLATES_DIR) -> str:
    """Render template ``name`` of ``templates_dir`` with ``values`` (strict, see module docstring)."""
    return fill_placeholders(expand_includes(name, templates_dir), values, source=name)
