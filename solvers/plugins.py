"""Methods and backends from outside the package: entry points, or a `package.module:Class` spelling.

Two entry-point groups, by the packaging ecosystem's convention (importlib.metadata; pytest's and Dask's
plugins are found the same way):

    [project.entry-points."suspension_drops.methods"]
    rk23 = "my_pkg.methods:RK23Method"        # an OdeSolver subclass (or a solvers.integrators.Method)

    [project.entry-points."suspension_drops.backends"]
    numpy = "my_pkg.sums:NumpySum"             # a pair-sum class with make_kernel's contract

Code that is not installed is named by where it lives: `--method my_module:MySolver` (importable from the
current directory or PYTHONPATH).  `Registry` is the one mapping both registries are: the built-ins first,
then the plugins, loaded on first use, so that a plugin importing this package while it is being imported
is no circular import.  A plugin that fails to load or breaks the contract is set aside with a one-line
reason that names it; asking for it raises that line, and the built-ins work as before.

Every plugin carries its `Provider` (distribution and version, or for uninstalled code the module and a
hash of its source file): a drop's settings, and so its key, name it, so that no store mixes two versions.
"""
from __future__ import annotations

import hashlib
import importlib
import inspect
import re
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.metadata import entry_points, packages_distributions, version

from .validation import InputError

PATH_SPELLING = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
_BUILTINS_ONLY = [False]  # inside builtins_only(): no plugin is listed, so generated pages do not depend on them


@contextmanager
def builtins_only():
    """Registries that list the built-ins alone while inside: the generated command reference
    (docs/cli_reference.md) is the same on every machine, whatever plugins it has installed."""
    _BUILTINS_ONLY[0] = True
    try:
        yield
    finally:
        _BUILTINS_ONLY[0] = False


@dataclass(frozen=True)
class Provider:
    """Who supplies a plugin: a distribution and its version, or a module and its source's hash."""

    name: str
    version: str

    def __str__(self) -> str:
        return f"{self.name}=={self.version}"


def source_provider(obj) -> Provider:
    """The provider of a class named by its path: the installed distribution that owns its top package, or
    else its module and the sha256 of the source file, so that an edited file is another version."""
    module = obj.__module__
    dists = packages_distributions().get(module.split(".")[0], [])
    if dists:
        return Provider(dists[0], version(dists[0]))
    try:
        source = inspect.getsourcefile(obj)
        digest = hashlib.sha256(open(source, "rb").read()).hexdigest()[:12] if source else "unknown"
    except (OSError, TypeError):
        digest = "unknown"
    return Provider(module, f"sha256-{digest}")


class PluginError(InputError):
    """A plugin that could not be loaded or does not meet its contract (one line, naming it)."""


def load_path(spelling: str):
    """The object a `package.module:Attribute` spelling names, or a PluginError naming it."""
    module, _, attr = spelling.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except ImportError as exc:
        raise PluginError(f"{spelling}: cannot import {module} ({exc.__class__.__name__}: {exc})") from None
    except AttributeError:
        raise PluginError(f"{spelling}: {module} has no attribute {attr!r}") from None


class Registry(Mapping):
    """Name -> entry: the built-ins, then the entry points of `group`, then any path spelling asked for.

    adapt(name, obj, provider) turns what a plugin offers into the registry's entry, or raises (TypeError,
    ValueError) saying which part of the contract it breaks.
    """

    def __init__(self, group: str, builtins: dict, adapt, what: str):
        self.group, self.builtins, self.adapt, self.what = group, dict(builtins), adapt, what
        self._plugins: dict | None = None
        self.broken: dict[str, str] = {}  # name -> the one-line reason it was set aside

    def _loaded(self) -> dict:
        if self._plugins is None:
            self._plugins = {}
            for ep in entry_points(group=self.group):
                if ep.name in self.builtins:
                    self.broken[ep.name] = (f"{self.what} plugin {ep.name!r} ({ep.value}) is not loaded: the name is "
                                            "a built-in's; register it under another name")
                    continue
                try:
                    dist = ep.dist
                    provider = Provider(dist.name, dist.version) if dist else source_provider(ep.load())
                    self._plugins[ep.name] = self.adapt(ep.name, ep.load(), provider)
                except Exception as exc:  # any failure of someone else's code: set aside, named, in one line
                    self.broken[ep.name] = (f"{self.what} plugin {ep.name!r} ({ep.value}, entry point {self.group}) "
                                            f"failed: {exc.__class__.__name__}: {exc}")
        return self._plugins

    def __getitem__(self, name):
        if name in self.builtins:
            return self.builtins[name]
        plugins = self._loaded()
        if name in plugins:
            return plugins[name]
        if name in self.broken:
            raise PluginError(self.broken[name])
        if isinstance(name, str) and PATH_SPELLING.match(name):
            obj = load_path(name)
            try:
                entry = self.adapt(name, obj, source_provider(obj))
            except (TypeError, ValueError, AttributeError) as exc:
                raise PluginError(f"{self.what} {name}: {exc}") from None
            plugins[name] = entry
            return entry
        raise KeyError(name)

    def __contains__(self, name) -> bool:
        try:
            self[name]
        except (KeyError, PluginError):
            return False
        return True

    def __iter__(self):
        yield from self.builtins
        if not _BUILTINS_ONLY[0]:
            yield from (n for n in self._loaded() if ":" not in n)  # the registered names, not the spellings asked

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def unknown(self, name) -> PluginError | InputError:
        """The error for a name that is neither registered nor loadable: the broken plugin's own line if it
        is one, else the registered names (and the path spelling)."""
        if name in self.broken:
            return PluginError(self.broken[name])
        return InputError(f"{self.what} must be one of {', '.join(self)} (or package.module:Class); got {name!r}")

    def lookup(self, name):
        """The entry, or the error `unknown` says, with a path spelling's own failure as its reason."""
        try:
            return self[name]
        except KeyError:
            raise self.unknown(name) from None


def safe_label(name: str) -> str:
    """A name as a file name may carry it: a path spelling's dots and colon become '-'."""
    return re.sub(r"[^A-Za-z0-9-]", "-", name)
