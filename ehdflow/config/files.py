"""Reading the user's files: one place that turns every read failure into a CaseError.

``read_text(path, key, what)`` and ``read_toml(path, key)`` name the key (or
option) the path came from, the path, and what was expected, so a missing
file, a directory, a permission problem, binary content or broken TOML is
one clear line, never a traceback. ``shipped(rel)`` finds a file shipped
with ehdflow (``cases/``, ``geometries/``, ``data/``): in an installed wheel
they are package data (``ehdflow/_shipped/``, found through
``importlib.resources``), in a checkout or an editable install they are the
repository's own folders.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ehdflow.errors import CaseError

#: the repository root of a checkout (the shipped cases/, geometries/ and data/ live there)
REPO_ROOT = Path(__file__).resolve().parents[2]
#: where a wheel installs them: ehdflow/_shipped/{cases,geometries,data}
PACKAGE_DATA = "_shipped"


def shipped_root() -> Path:
    """The folder holding the shipped ``cases/``, ``geometries/`` and ``data/``: the package data of an
    installed wheel when present, else the repository root of the checkout."""
    from importlib.resources import files

    try:
        data = Path(str(files("ehdflow") / PACKAGE_DATA))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - ehdflow always importable here
        data = None
    if data is not None and (data / "cases").is_dir():
        return data
    return REPO_ROOT


#: the UTF-8 byte-order mark some editors (and spreadsheet exports) put at the start of a file
UTF8_BOM = b"\xef\xbb\xbf"


def read_text(path, key: str, what: str = "a readable text file") -> str:
    """The UTF-8 text of ``path`` (a leading byte-order mark dropped: ``utf-8-sig``); CaseError(key, path, what)
    when it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise CaseError(key, str(path), what.replace("a readable", "an existing"), "no such file") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # directory, permissions, binary, NUL in the name
        raise CaseError(key, str(path), what, type(exc).__name__) from None


def read_toml(path, key: str = "case file") -> dict:
    """The parsed TOML of ``path`` (a leading UTF-8 byte-order mark dropped); CaseError naming ``key`` on a
    missing, unreadable or invalid file."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
        return tomllib.loads(data.removeprefix(UTF8_BOM).decode("utf-8"))
    except FileNotFoundError:
        raise CaseError(key, str(path), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(key, str(path), "valid TOML", str(exc)) from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # directory, permissions, binary, NUL in the name
        raise CaseError(key, str(path), "a readable TOML file", type(exc).__name__) from None


def shipped(rel: str) -> Path:
    """A file or folder shipped with ehdflow (``cases/…``, ``data/…``); CaseError if this copy lacks it."""
    p = shipped_root() / rel
    if not p.exists():
        raise CaseError("shipped file", str(p), "a file of the ehdflow installation (cases/, geometries/, data/); "
                        "this installation lacks it - reinstall ehdflow")
    return p
