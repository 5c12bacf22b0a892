"""Declarations and constants of the firmware core, read from its public headers.

Nothing here is copied by hand from the C side: the headers in
``firmware/core/include/mecanum/*.h`` are run through the C preprocessor
(``gcc -E -P``) against a minimal set of stand-in C library headers, and the
result is handed to cffi after :func:`clean_for_cffi` removes the few C99
constructs cffi's parser does not accept. Object-like integer macros (Q-format
shifts, limits, error codes written as ``#define``) are evaluated separately by
:func:`header_macros`, because the preprocessor erases them from the
declarations.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["CdefError", "clean_for_cffi", "header_cdef", "header_macros", "public_headers"]


class CdefError(RuntimeError):
    """The public headers could not be turned into cffi declarations."""


# Stand-ins for the C library headers the core may include. cffi knows the
# fixed-width integer types, bool and size_t natively; the real system headers
# would drag in compiler builtins and duplicate typedefs that cffi refuses.
_FAKE_LIBC = {
    "stdint.h": "\n".join(
        [
            "#define INT8_MIN (-128)",
            "#define INT8_MAX 127",
            "#define UINT8_MAX 255",
            "#define INT16_MIN (-32768)",
            "#define INT16_MAX 32767",
            "#define UINT16_MAX 65535",
            "#define INT32_MIN (-2147483647-1)",
            "#define INT32_MAX 2147483647",
            "#define UINT32_MAX 4294967295u",
            "#define INT64_MIN (-9223372036854775807-1)",
            "#define INT64_MAX 9223372036854775807",
            "#define UINT64_MAX 18446744073709551615u",
            "#define INT8_C(x) x",
            "#define INT16_C(x) x",
            "#define INT32_C(x) x",
            "#define INT64_C(x) x",
            "#define UINT8_C(x) x",
            "#define UINT16_C(x) x",
            "#define UINT32_C(x) x ## u",
            "#define UINT64_C(x) x ## u",
            "#define SIZE_MAX 18446744073709551615u",
            "",
        ]
    ),
    "stdbool.h": "#define true 1\n#define false 0\n",
    "stddef.h": "#define NULL 0\n#define offsetof(t, m) 0\n",
    "limits.h": "#define CHAR_BIT 8\n#define INT_MAX 2147483647\n#define INT_MIN (-2147483647-1)\n"
    "#define UINT_MAX 4294967295u\n",
}

_ROOT = Path(__file__).resolve().parents[4]
INCLUDE_DIR = _ROOT / "firmware" / "core" / "include"


def public_headers(include_dir: Path = INCLUDE_DIR) -> list[Path]:
    """Every public header of the core, in a stable order."""
    headers = sorted((include_dir / "mecanum").glob("*.h"))
    if not headers:
        raise CdefError(f"no public headers found in {include_dir / 'mecanum'}")
    return headers


def _cc() -> str:
    cc = os.environ.get("CC_HOST") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise CdefError("no C preprocessor found (gcc); it is needed to read the core's headers")
    return cc


def _preprocess(source: str, include_dir: Path, extra: list[str]) -> str:
    with tempfile.TemporaryDirectory(prefix="mec-cdef-") as tmp:
        fake = Path(tmp) / "libc"
        fake.mkdir()
        for name, text in _FAKE_LIBC.items():
            (fake / name).write_text(text)
        src = Path(tmp) / "all.c"
        src.write_text(source)
        cmd = [
            _cc(), "-E", *extra, "-std=c99", "-nostdinc", "-undef",
            "-I", str(fake), "-I", str(include_dir), str(src),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise CdefError("preprocessing the core's headers failed:\n" + proc.stderr)
        return proc.stdout


def _includes(headers: list[Path], include_dir: Path) -> str:
    return "".join(f'#include "{h.relative_to(include_dir).as_posix()}"\n' for h in headers)


def _skip_balanced(text: str, start: int, open_ch: str, close_ch: str) -> int:
    """Index just past the bracket group that opens at ``text[start]``."""
    depth = 0
    for i in range(start, len(text)):
        if text[i] == open_ch:
            depth += 1
        elif text[i] == close_ch:
            depth -= 1
            if depth == 0:
                return i + 1
    raise CdefError(f"unbalanced {open_ch}{close_ch} in the preprocessed headers")


def clean_for_cffi(text: str) -> str:
    """Remove what cffi's C parser does not accept from preprocessed C99 declarations.

    Removed: ``_Static_assert``/``static_assert`` declarations, ``__attribute__((...))``
    and ``__extension__``, the ``restrict``/``inline`` qualifiers, and every function that
    has a body (``static inline`` helpers: they are not exported by the shared library, so
    cffi could not call them anyway). Declarations themselves are left untouched.
    """
    out: list[str] = []
    i = 0
    n = len(text)
    word = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
    while i < n:
        m = word.match(text, i)
        if m and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            w = m.group(0)
            if w in ("_Static_assert", "static_assert"):
                j = text.index("(", m.end())
                j = _skip_balanced(text, j, "(", ")")
                while j < n and text[j] in " \t\n;":
                    j += 1
                i = j
                continue
            if w in ("__attribute__", "__attribute", "__declspec", "__asm__", "asm", "__asm"):
                j = m.end()
                while j < n and text[j].isspace():
                    j += 1
                if j < n and text[j] == "(":
                    j = _skip_balanced(text, j, "(", ")")
                i = j
                continue
            if w in ("__extension__", "restrict", "__restrict", "__restrict__", "inline",
                     "__inline", "__inline__"):
                i = m.end()
                continue
            out.append(w)
            i = m.end()
            continue
        ch = text[i]
        if ch == "{":
            # A brace right after a closing parenthesis (ignoring blanks) opens a
            # function body: drop the whole definition back to the previous
            # top-level statement end.
            prev = "".join(out).rstrip()
            if prev.endswith(")"):
                cut = max(prev.rfind(";"), prev.rfind("}"))
                del out[:]
                out.append(prev[: cut + 1] + "\n")
                i = _skip_balanced(text, i, "{", "}")
                continue
        out.append(ch)
        i += 1
    cleaned = "".join(out)
    # File-scope statics with an initialiser (constant tables in a header) are
    # not symbols of the library either.
    cleaned = re.sub(r"(^|[;}])\s*static\b[^;{}]*=[^;]*;", r"\1", cleaned)
    return re.sub(r"\n\s*\n+", "\n", cleaned)


def header_cdef(include_dir: Path = INCLUDE_DIR) -> str:
    """The cffi cdef for all public headers, generated from the headers themselves."""
    headers = public_headers(include_dir)
    text = _preprocess(_includes(headers, include_dir), include_dir, ["-P"])
    return clean_for_cffi(text)


_INT_SUFFIX = re.compile(r"\b(0[xX][0-9a-fA-F]+|\d+)(?:[uU](?:ll|LL|l|L)?|(?:ll|LL|l|L)[uU]?)\b")
_CAST = re.compile(r"\(\s*(?:const\s+)?(u?int(8|16|32|64)_t|unsigned|int|long|size_t)\s*\)")
_SAFE_EXPR = re.compile(r"^[0-9a-fA-FxX\s()+\-*/%<>&|^~]*$")
_BITS = {"8": 8, "16": 16, "32": 32, "64": 64}


def _eval_c_int(expr: str) -> int | None:
    """Value of a fully expanded C integer constant expression, or None if unsure.

    Only literals, casts to fixed-width types and arithmetic/bitwise operators are
    accepted; a cast of the whole expression to an unsigned type wraps the value.
    """
    expr = expr.strip()
    while expr.startswith("(") and _skip_balanced(expr, 0, "(", ")") == len(expr):
        expr = expr[1:-1].strip()
    wrap_bits: int | None = None
    signed_wrap = False
    mcast = _CAST.match(expr)
    if mcast and mcast.end() < len(expr):
        rest = expr[mcast.end():].strip()
        if rest.startswith("(") and _skip_balanced(rest, 0, "(", ")") == len(rest) or re.fullmatch(
            r"-?\s*(0[xX][0-9a-fA-F]+|\d+)[uUlL]*", rest
        ):
            name = mcast.group(1)
            if mcast.group(2):
                wrap_bits = _BITS[mcast.group(2)]
                signed_wrap = not name.startswith("u")
            expr = rest
    expr = _CAST.sub(" ", expr)
    expr = _INT_SUFFIX.sub(lambda m: m.group(1), expr)
    if not expr or not _SAFE_EXPR.match(expr) or "//" in expr:
        return None
    py = re.sub(r"(?<![<>])/(?![/=])", "//", expr)
    py = re.sub(r"\b0([0-7]+)\b", r"0o\1", py)  # C octal literals
    try:
        value = eval(py, {"__builtins__": {}}, {})  # noqa: S307 - checked charset above
    except (SyntaxError, ZeroDivisionError, TypeError, ValueError):
        return None
    if not isinstance(value, int):
        return None
    if wrap_bits is not None:
        value &= (1 << wrap_bits) - 1
        if signed_wrap and value >= 1 << (wrap_bits - 1):
            value -= 1 << wrap_bits
    return value


def header_macros(include_dir: Path = INCLUDE_DIR) -> dict[str, int]:
    """Every object-like macro of the public headers that is an integer constant."""
    headers = public_headers(include_dir)
    libc = "".join(f"#include <{name}>\n" for name in _FAKE_LIBC)
    base = set(_define_names(_preprocess(libc, include_dir, ["-dM"])))
    defs = _define_names(_preprocess(_includes(headers, include_dir), include_dir, ["-dM"]))
    names = [nm for nm in defs if nm not in base and not nm.startswith("_")]
    if not names:
        return {}
    probe = _includes(headers, include_dir) + "".join(
        f'"@@{nm}" {nm}\n' for nm in names
    )
    expanded = _preprocess(probe, include_dir, ["-P"])
    values: dict[str, int] = {}
    for line in expanded.splitlines():
        m = re.match(r'^"@@(\w+)"\s*(.*)$', line)
        if m:
            v = _eval_c_int(m.group(2))
            if v is not None:
                values[m.group(1)] = v
    return values


def _define_names(dump: str) -> list[str]:
    names = []
    for line in dump.splitlines():
        m = re.match(r"#define\s+([A-Za-z_]\w*)(\(?)", line)
        if m and not m.group(2):
            names.append(m.group(1))
    return names
