"""Reading TOML files (scenarios, gains, bounds) with one-line errors.

A file is read with a cap (:data:`MAX_TOML_BYTES`: a scenario or gains file is a few kB),
must be a regular file (a FIFO would block the read), may start with a UTF-8 byte-order
mark (editors on Windows write one; TOML itself does not allow it), and may not nest
deeper than Python's recursion allows (tomllib recurses per level).
"""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["MAX_TOML_BYTES", "read_toml"]

#: Largest TOML file read [bytes].
MAX_TOML_BYTES = 1_000_000

_BOM = "\ufeff"


def _read_bytes(path: Path) -> bytes:
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise ConfigError(f"file not found: {path}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{path} is a directory, not a TOML file")
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{path} is not a regular file (a TOML file is expected)")
        data = os.read(fd, MAX_TOML_BYTES + 1)
        while len(data) <= MAX_TOML_BYTES:
            more = os.read(fd, MAX_TOML_BYTES + 1 - len(data))
            if not more:
                break
            data += more
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if len(data) > MAX_TOML_BYTES:
        raise ConfigError(f"{path}: larger than the {MAX_TOML_BYTES} bytes allowed for a "
                          "TOML file")
    return data


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file with a clear error for a missing or malformed one."""
    data = _read_bytes(Path(path))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text (TOML files are UTF-8)") from None
    text = text.removeprefix(_BOM)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to read (a scenario or gains file "
                          "nests a few levels)") from None
