"""The controller registry: built-in laws, a user's file, and installed plug-ins.

A controller is found by a *spec*, a string:

* a registered name (``pid``, ``smc``, ``stsmc``, ... — :func:`available_controllers`);
* ``path/to/file.py:ClassName``: the file is imported (once, under a private module name)
  and the class, a :class:`~arm3dof.controllers.base.Controller` subclass, is registered
  under its ``name``;
* ``package.module:ClassName``: the same from an importable module;
* the name of an entry point of the group ``arm3dof.controllers`` (an installed package's
  ``[project.entry-points."arm3dof.controllers"] name = "package.module:Class"``), loaded
  the first time a name is not found.

Every class remembers where it came from (``source``: the spec that loads it again), so a
worker process of a sweep, which starts with only the built-ins, loads the same class.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import ConfigError, UnknownName
from .plugin import PluginError

if TYPE_CHECKING:
    from .base import Controller

__all__ = [
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "available_controllers",
    "get_controller",
    "register",
]


#: name -> controller class; filled by :func:`register`.
CONTROLLERS: dict[str, type[Controller]] = {}
#: The entry-point group installed packages register controllers in.
ENTRY_POINT_GROUP = "arm3dof.controllers"
_entry_points_loaded = False


def register(cls: type[Controller]) -> type[Controller]:
    """Class decorator adding a controller to :data:`CONTROLLERS` under ``cls.name``.

    Raises:
        ConfigError: the class does not say its name or gains, or another class already
            holds the name.
    """
    from .base import Controller

    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError(f"{cls!r} is not a subclass of arm3dof.controllers.Controller")
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name.isidentifier() or name != name.lower():
        raise ConfigError(f"controller class {cls.__qualname__} needs a `name`: a lower-case "
                          f"identifier such as 'pd_gravity', got {name!r}")
    gains = getattr(cls, "gain_names", None)
    if not isinstance(gains, tuple) or not all(isinstance(g, str) for g in gains):
        raise ConfigError(f"controller {name!r}: `gain_names` must be a tuple of gain names")
    from .options import OPTIONS

    bad = sorted(set(getattr(cls, "options", ())) - set(OPTIONS))
    if bad:
        raise ConfigError(f"controller {name!r}: unknown option(s) {bad} in `options`; "
                          f"allowed: {', '.join(OPTIONS)}")
    cls.theory.validate(name, gains)
    if "law" in cls.options and cls.theory.surface is None:
        raise ConfigError(f"controller {name!r} takes the `law` option but declares no "
                          "sliding surface gain (Theory(surface=...))")
    held = CONTROLLERS.get(name)
    if held is not None and held is not cls and _origin(held) != _origin(cls):
        raise ConfigError(f"controller name {name!r} is taken by {_origin(held)}; give "
                          f"{cls.__qualname__} another `name`")
    CONTROLLERS[name] = cls
    if not getattr(cls, "source", ""):
        cls.source = name
    return cls


def _origin(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - must not break the rest
            raise PluginError(f"the controller plug-in {ep.name!r} ({ep.value}) failed to "
                              f"load: {_what(exc)}") from exc
        if getattr(cls, "name", None) != ep.name:
            raise ConfigError(f"the controller plug-in {ep.name!r} ({ep.value}) has name "
                              f"{getattr(cls, 'name', None)!r}; it must match the entry point")
        register(cls)
        cls.source = ep.value


def _what(exc: BaseException) -> str:
    """An exception as ``Type: message`` (``sys.exit(code)`` said as such)."""
    if isinstance(exc, SystemExit):
        return f"it called sys.exit({exc.code!r}) at import"
    return f"{type(exc).__name__}: {exc}"


def _from_file(path_text: str, class_name: str, spec: str) -> type[Controller]:
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise ConfigError(f"controller {spec!r}: no file {path}")
    real = path.resolve()
    module_name = "arm3dof_user_" + hashlib.sha256(str(real).encode()).hexdigest()[:12]
    module = sys.modules.get(module_name)
    if module is None:
        loader_spec = importlib.util.spec_from_file_location(module_name, real)
        if loader_spec is None or loader_spec.loader is None:
            raise ConfigError(f"controller {spec!r}: {real} is not a Python file")
        module = importlib.util.module_from_spec(loader_spec)
        sys.modules[module_name] = module
        try:
            loader_spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's code: one line
            del sys.modules[module_name]
            raise PluginError(f"controller {spec!r}: importing {real} failed: "
                              f"{_what(exc)}") from exc
    return _class_of(module, class_name, spec, f"{real}:{class_name}")


def _from_module(module_name: str, class_name: str, spec: str) -> type[Controller]:
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"controller {spec!r}: cannot import {module_name} ({exc})") from None
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's code: one line
        raise PluginError(f"controller {spec!r}: importing {module_name} failed: "
                          f"{_what(exc)}") from exc
    return _class_of(module, class_name, spec, spec)


def _class_of(module: object, class_name: str, spec: str, source: str) -> type[Controller]:
    from .base import Controller

    cls = getattr(module, class_name, None)
    if cls is None:
        found = sorted(k for k, v in vars(module).items()
                       if isinstance(v, type) and issubclass(v, Controller) and v is not Controller)
        raise ConfigError(f"controller {spec!r}: no class {class_name!r} there"
                          + (f"; controller classes: {', '.join(found)}" if found else ""))
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError(f"controller {spec!r}: {class_name} is not a subclass of "
                          "arm3dof.controllers.Controller")
    register(cls)
    cls.source = source
    return cls


def get_controller(spec: str) -> type[Controller]:
    """The controller class a spec names (see the module docstring).

    Raises:
        UnknownName: not a registered name (the message lists them and suggests one).
        ConfigError: a file or module spec that cannot be loaded, or a class that is not
            a controller.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise UnknownName("controller", str(spec), available_controllers())
    spec = spec.strip()
    if ":" in spec:
        where, _, class_name = spec.rpartition(":")
        if not class_name.isidentifier():
            raise ConfigError(f"controller {spec!r}: expected FILE.py:ClassName or "
                              "package.module:ClassName")
        if where.endswith(".py") or "/" in where or "\\" in where:
            return _from_file(where, class_name, spec)
        return _from_module(where, class_name, spec)
    name = spec.lower()
    if name not in CONTROLLERS:
        _load_entry_points()
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownName("controller", spec, available_controllers()) from None


def available_controllers() -> list[str]:
    """Names of the registered controllers in registration order (built-ins first, then
    installed plug-ins, then files loaded so far)."""
    _load_entry_points()
    return list(CONTROLLERS)

