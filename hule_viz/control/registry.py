"""The controller registry: the one source of the controller names every surface offers.

A controller is a name and a factory ``(robot, cfg) -> Controller``
(:class:`hule_viz.control.base.Controller`). The built-in ones are registered by
:mod:`hule_viz.control`; a script adds its own with :func:`register_controller`; an installed
package adds its own through the entry-point group :data:`ENTRY_POINT_GROUP`::

    [project.entry-points."hule_viz.controllers"]
    pd = "my_package.pd:make_pd"

Registration alone makes the name valid everywhere: the ``controller`` parameter
(:data:`hule_viz.params.TABLE`), ``hule-viz run --controller``, Z-width sweeps (a controller the
lockstep batch does not know runs on the serial path), the HTTP API, the page's controller list,
recordings and their replay, and ``hule-viz controllers``.

Entry points are listed when the registry is first read and loaded when first built, so a
broken plug-in does not hide the others: asking for it raises :class:`ControllerLoadError`,
which names the package and the entry point. Two registrations of one name from different
sources are refused (:class:`ControllerLoadError` naming both).

This module imports nothing heavy (no numpy, no Pinocchio): the parameter table reads the names
from it.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any

from hule_viz.errors import ParamError

if TYPE_CHECKING:
    from hule_viz.config import SessionConfig
    from hule_viz.control.base import Controller
    from hule_viz.model import RobotModel

__all__ = [
    "ENTRY_POINT_GROUP",
    "ControllerInfo",
    "ControllerLoadError",
    "Factory",
    "UnknownController",
    "controller_info",
    "controller_names",
    "controllers",
    "load_factory",
    "on_registry_change",
    "problems",
    "recorded_channels",
    "rediscover",
    "register_controller",
    "unregister_controller",
]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "hule_viz.controllers"
"""The entry-point group third-party controllers register under (``NAME = module:factory``)."""

BUILTIN_PACKAGE = "hule_viz"
"""The source package of the built-in controllers."""

Factory = Callable[["RobotModel", "SessionConfig"], "Controller"]
"""``factory(robot, cfg) -> Controller``: builds a controller for a robot and a configuration."""


class UnknownController(ParamError):
    """A controller name that is not registered: a :class:`ParamError` on ``controller``.

    ``controller`` is the name asked for, ``valid`` the registered names (in the message too).
    """

    def __init__(self, controller: str, valid: Sequence[str]) -> None:
        self.controller = controller
        self.valid = tuple(valid)
        super().__init__(
            "controller", f"unknown controller {controller!r}; valid names: {', '.join(self.valid)}"
        )

    def __reduce__(self) -> tuple[type, tuple[str, tuple[str, ...]]]:  # type: ignore[override]
        return (UnknownController, (self.controller, self.valid))


class ControllerLoadError(ParamError):
    """A registered controller that cannot be built: its entry point does not load, is not a
    factory, returns something that is not a :class:`Controller`, or clashes with another
    registration. The message names the controller, its package and its entry point."""

    def __init__(self, message: str) -> None:
        super().__init__("controller", message)

    def __reduce__(self) -> tuple[type, tuple[str]]:  # type: ignore[override]
        return (ControllerLoadError, (self.message,))


@dataclass
class ControllerInfo:
    """One registered controller.

    ``package`` is the distribution it comes from (``hule_viz`` for the built-ins, ``__main__``
    or the calling module for :func:`register_controller`), ``entry_point`` its entry point as
    written in the package's metadata (``"pd = my_package.pd:make_pd"``; empty when registered
    in code). ``hidden`` controllers are buildable by name but not offered as a choice (the
    paddle's ``render``).
    """

    name: str
    package: str
    doc: str = ""
    entry_point: str = ""
    version: str = ""
    """The source package's version ("" when registered in code by a script)."""
    hidden: bool = False
    factory: Factory | None = None
    """The factory; None until an entry point is loaded."""
    error: str = ""
    """Why the entry point failed to load ("" if it loaded or was not tried yet)."""
    channels: tuple[str, ...] = ()
    """The trace channels of the last controller built from it in this process."""
    channel_doc: dict[str, str] = field(default_factory=dict)
    """``{channel: "[unit] meaning"}`` of :attr:`channels`."""
    _ep: metadata.EntryPoint | None = field(default=None, repr=False)

    def where(self) -> str:
        """``controller 'pd' (package my-pkg, entry point 'pd = my_package.pd:make_pd' in
        group hule_viz.controllers)``: the words every error about it uses."""
        if self.entry_point:
            return (
                f"controller {self.name!r} (package {self.package}, entry point "
                f"{self.entry_point!r} in group {ENTRY_POINT_GROUP})"
            )
        return f"controller {self.name!r} (registered by {self.package})"

    def describe(self) -> dict[str, Any]:
        """JSON-ready: name, package, version, entry_point, doc, hidden, loaded, error."""
        return {
            "name": self.name,
            "package": self.package,
            "version": self.version,
            "entry_point": self.entry_point,
            "doc": self.doc,
            "hidden": self.hidden,
            "loaded": self.factory is not None,
            "error": self.error,
        }


_lock = threading.RLock()
_REGISTRY: dict[str, ControllerInfo] = {}
_discovered = False
_PROBLEMS: list[str] = []
_LISTENERS: list[Callable[[], None]] = []


def on_registry_change(fn: Callable[[], None]) -> None:
    """Call ``fn()`` after every change of the registry (the parameter table's choices)."""
    _LISTENERS.append(fn)


def _changed() -> None:
    for fn in _LISTENERS:
        fn()


def _doc_of(obj: Any) -> str:
    text = (getattr(obj, "__doc__", None) or "").strip()
    return text.splitlines()[0] if text else ""


def register_controller(
    name: str,
    factory: Factory,
    *,
    doc: str = "",
    package: str | None = None,
    hidden: bool = False,
    replace: bool = False,
) -> ControllerInfo:
    """Register ``factory`` under ``name`` (in this process).

    Args:
        name: the controller's name (``--controller NAME``); letters, digits, ``_`` and ``-``.
        factory: ``factory(robot, cfg) -> Controller`` (a class with that constructor serves).
        doc: one line for listings; default: the first line of the factory's docstring.
        package: the source shown by ``hule-viz controllers``; default: the factory's module.
        hidden: buildable by name but not offered as a choice.
        replace: allow replacing an existing registration of ``name``.

    Raises:
        ParamError: a bad name or a factory that is not callable.
        ControllerLoadError: ``name`` is registered already (and ``replace`` is false).
    """
    if not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ParamError("controller", f"name must be letters, digits, _ or -; got {name!r}")
    if not callable(factory):
        raise ParamError("controller", f"the factory of {name!r} is not callable: {factory!r}")
    source = package or getattr(factory, "__module__", None) or "__main__"
    info = ControllerInfo(name, source, doc or _doc_of(factory), hidden=hidden, factory=factory)
    if source == BUILTIN_PACKAGE:
        info.version = _version(BUILTIN_PACKAGE)
    with _lock:
        if package != BUILTIN_PACKAGE:
            _discover()  # a clash with an installed plug-in is found now, not later
        old = _REGISTRY.get(name)
        if old is not None and not replace:
            raise ControllerLoadError(
                f"{name!r} is registered twice: {old.where()} and by {source}"
            )
        _REGISTRY[name] = info
    _changed()
    return info


def unregister_controller(name: str) -> None:
    """Remove ``name`` from the registry (a test's or a script's own registration)."""
    with _lock:
        _REGISTRY.pop(name, None)
    _changed()


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:  # a source tree that is not installed
        return ""


def _ep_text(ep: metadata.EntryPoint) -> str:
    return f"{ep.name} = {ep.value}"


def _discover() -> None:
    """List the entry points of :data:`ENTRY_POINT_GROUP` once (nothing is imported here)."""
    global _discovered
    if _discovered:
        return
    _discovered = True
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        package = dist.metadata["Name"] if dist is not None else "?"
        version = dist.version if dist is not None else ""
        info = ControllerInfo(ep.name, package, entry_point=_ep_text(ep), version=version, _ep=ep)
        old = _REGISTRY.get(ep.name)
        if old is not None:
            if old.entry_point == info.entry_point and old.package == info.package:
                continue  # one distribution seen twice on sys.path
            if not old.entry_point:  # a built-in or in-process registration keeps its name
                _PROBLEMS.append(f"{info.where()} is not used: {ep.name!r} is {old.where()}")
                log.error("%s", _PROBLEMS[-1])
                continue
            info.error = f"{ep.name!r} is registered twice: {old.where()} and {info.where()}"
            info.factory = None
            log.error("%s", info.error)
            _REGISTRY[ep.name] = info  # neither is built: the clash is an error, never a pick
            continue
        _REGISTRY[ep.name] = info


def rediscover() -> None:
    """List the entry points again (after a distribution was added to ``sys.path``)."""
    global _discovered
    with _lock:
        for name in [n for n, i in _REGISTRY.items() if i.entry_point]:
            del _REGISTRY[name]
        _discovered = False
        _PROBLEMS.clear()
        _discover()
    _changed()


def problems() -> list[str]:
    """Entry points that were not registered, each with the reason (a name clash)."""
    with _lock:
        _discover()
        return list(_PROBLEMS)


def controllers(include_hidden: bool = False) -> list[ControllerInfo]:
    """Every registered controller, built-ins first, then in registration order."""
    with _lock:
        _discover()
        return [i for i in _REGISTRY.values() if include_hidden or not i.hidden]


def controller_names(include_hidden: bool = False) -> tuple[str, ...]:
    """The names a person may choose (the ``controller`` parameter's choices)."""
    return tuple(i.name for i in controllers(include_hidden))


def controller_info(name: str) -> ControllerInfo:
    """The registration of ``name``.

    Raises:
        UnknownController: ``name`` is not registered (the message lists the valid names).
    """
    with _lock:
        _discover()
        info = _REGISTRY.get(name)
    if info is None:
        raise UnknownController(name, controller_names())
    return info


def load_factory(name: str) -> Factory:
    """The factory of ``name``, loading its entry point on first use.

    Raises:
        UnknownController: ``name`` is not registered.
        ControllerLoadError: the entry point fails to import, is not callable, or clashes with
            another registration (the message names the package and the entry point).
    """
    info = controller_info(name)
    with _lock:
        if info.error:
            raise ControllerLoadError(info.error)
        if info.factory is None:
            assert info._ep is not None
            try:
                obj = info._ep.load()
            except Exception as exc:  # an import error of a third-party module: reported as such
                info.error = f"{info.where()} failed to load: {type(exc).__name__}: {exc}"
                raise ControllerLoadError(info.error) from exc
            if not callable(obj):
                info.error = f"{info.where()} is not a factory (robot, cfg) -> Controller: {obj!r}"
                raise ControllerLoadError(info.error)
            info.factory = obj
            info.doc = info.doc or _doc_of(obj)
        return info.factory


def recorded_channels(name: str) -> tuple[tuple[str, ...], dict[str, str]]:
    """(channels, channel_doc) of the last controller ``name`` built in this process (empty
    when none was built or the name is not registered)."""
    with _lock:
        info = _REGISTRY.get(name)
        return ((), {}) if info is None else (info.channels, dict(info.channel_doc))


def check_controller(name: str, obj: object) -> None:
    """Raise :class:`ControllerLoadError` unless ``obj`` (built by ``name``'s factory) has every
    method of the :class:`~hule_viz.control.base.Controller` protocol; then record its
    channels (:func:`recorded_channels`)."""
    required = ("reset", "compute", "set_params", "telemetry", "channels", "channel_doc",
                "write_channels")  # fmt: skip
    missing = [m for m in required if not callable(getattr(obj, m, None))]
    if not isinstance(getattr(obj, "name", None), str):
        missing.insert(0, "a name")
    if missing:
        info = controller_info(name)
        raise ControllerLoadError(
            f"{info.where()} built {type(obj).__name__}, which lacks {', '.join(missing)} "
            "(subclass hule_viz.Controller for the defaults)"
        )
    info = controller_info(name)
    with _lock:
        info.channels = tuple(obj.channels())  # type: ignore[attr-defined]
        info.channel_doc = dict(obj.channel_doc())  # type: ignore[attr-defined]
