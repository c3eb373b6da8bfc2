"""Where compiled loops are kept, and whether that place can be trusted with code.

:func:`cache_dir` is ``$ARM3DOF_CACHE`` when it is an absolute path, else
``$HOME/.cache/arm3dof`` when ``HOME`` is an absolute path (unset: the account's home
directory). An empty or relative ``ARM3DOF_CACHE`` or ``HOME`` never means the working
directory or ``/.cache``: the process then uses a *private temporary cache* (``mkdtemp``,
mode 0700, removed at exit) and says so in one line on stderr; so it does when the cache
directory, a directory above it, or a file in it could let another user plant code
(:func:`unsafe_reason`, :func:`file_reason`). Missing directories are created mode 0700
whatever the umask.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import sys
import tempfile
import threading
from pathlib import Path

__all__ = ["cache_dir", "fallback", "file_reason", "private", "unsafe_reason"]


def _requested() -> tuple[Path | None, str]:
    """The cache directory the environment asks for, or (None, why it cannot be used)."""
    env = os.environ.get("ARM3DOF_CACHE")
    if env is not None:
        if env and os.path.isabs(env):
            return Path(env), ""
        return None, f"ARM3DOF_CACHE={env!r} is not an absolute path"
    home = os.environ.get("HOME")
    if home is None:
        import pwd

        home = pwd.getpwuid(os.getuid()).pw_dir
    if home and os.path.isabs(home):
        return Path(home) / ".cache" / "arm3dof", ""
    return None, f"HOME={home!r} is not an absolute path"


_private_dir: list[Path] = []
_warned: set[str] = set()
_dir_lock = threading.Lock()


def private() -> Path:
    """The process's private temporary cache (made once, mode 0700, removed at exit)."""
    if not _private_dir:
        path = Path(tempfile.mkdtemp(prefix="arm3dof-cache-"))
        _private_dir.append(path)
        atexit.register(shutil.rmtree, path, True)
    return _private_dir[0]


def _make(path: Path) -> None:
    """Create the missing directories of ``path``, each mode 0700 (whatever the umask)."""
    missing = []
    cur = path
    while not os.path.lexists(cur) and cur != cur.parent:
        missing.append(cur)
        cur = cur.parent
    for d in reversed(missing):
        try:
            os.mkdir(d, 0o700)
        except FileExistsError:
            continue
        os.chmod(d, 0o700)


def _links_reason(path: Path, uid: int, depth: int = 0) -> str:
    """A symlink on the way to ``path``, followed link by link, that another user (not
    root) owns, or ""."""
    if depth > 40:
        return f"{path}: too many levels of symlinks"
    cur = Path(path.anchor)
    parts = path.parts[1:]
    for i, part in enumerate(parts):
        cur = cur / part
        try:
            st = os.lstat(cur)
        except OSError as exc:
            return f"{cur}: {exc.strerror}"
        if stat.S_ISLNK(st.st_mode):
            if st.st_uid not in (uid, 0):
                return f"{cur} is a symlink owned by another user (uid {st.st_uid})"
            rest = Path(os.path.normpath(Path(cur.parent, os.readlink(cur), *parts[i + 1:])))
            return _links_reason(rest, uid, depth + 1)
    return ""


def unsafe_reason(path: Path, final: bool = True) -> str:
    """Why ``path`` (an absolute directory) may not hold code this process loads, or "".

    Refused: a symlink on the way owned by another user (not root); a directory on the
    resolved way not owned by this user or root, or writable by group/others without the
    sticky bit (``/tmp`` is fine); the cache directory itself not owned by this user,
    writable by group/others, or not a directory. ``final=False``: ``path`` is only a
    directory on the way (checked before creating what is below it).
    """
    uid = os.geteuid()
    why = _links_reason(path, uid)
    if why:
        return why
    real = Path(os.path.realpath(path))
    cur = Path(real.anchor)
    for part in ("", *real.parts[1:]):
        cur = cur / part if part else cur
        try:
            st = os.stat(cur)
        except OSError as exc:
            return f"{cur}: {exc.strerror}"
        last = final and cur == real
        if not stat.S_ISDIR(st.st_mode):
            return f"{cur} is not a directory"
        if st.st_uid != uid and (last or st.st_uid != 0):
            return f"{cur} is owned by another user (uid {st.st_uid})"
        if st.st_mode & 0o022 and (last or not st.st_mode & stat.S_ISVTX):
            return f"{cur} is writable by group or others (mode {st.st_mode & 0o7777:o})"
    return ""


def file_reason(path: Path) -> str:
    """Why the existing file ``path`` may not be trusted (not a regular file of ours,
    writable by group/others), or ""."""
    st = os.lstat(path)
    if not stat.S_ISREG(st.st_mode):
        return f"{path} is not a regular file"
    if st.st_uid != os.geteuid():
        return f"{path} is owned by another user (uid {st.st_uid})"
    if st.st_mode & 0o022:
        return f"{path} is writable by group or others (mode {st.st_mode & 0o7777:o})"
    return ""


def fallback(requested: str, why: str) -> Path:
    """The private cache, saying once per reason why the requested one is not used."""
    if why not in _warned:
        _warned.add(why)
        print(f"arm3dof: warning: not using the native cache {requested}: {why}; using a "
              "private temporary cache for this run", file=sys.stderr, flush=True)
    return private()


def cache_dir() -> Path:
    """Where compiled loops are kept and loaded from: the requested cache (module
    docstring), created mode 0700 if missing, or the private temporary cache when the
    request is empty, relative or unsafe (one line on stderr)."""
    path, why = _requested()
    with _dir_lock:
        if path is None:
            return fallback("(none)", why)
        above = path
        while not os.path.lexists(above) and above != above.parent:
            above = above.parent
        why = unsafe_reason(above, final=above == path)
        if why:  # nothing is created through an unsafe way
            return fallback(str(path), why)
        try:
            _make(path)
        except OSError as exc:
            return fallback(str(path), f"cannot create it ({exc.strerror})")
        why = unsafe_reason(path)
        return fallback(str(path), why) if why else path
