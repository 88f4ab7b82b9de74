"""Which tasks exist, found by name: the built-in games, the games of installed packages, and
games registered while a program runs.

- :func:`register` adds a game by name, from a :class:`~twolip.games.Game` subclass or a
  ``"module:Class"`` string (imported when the game is first used).
- An installed package adds games with no code to run: an entry point in the group
  :data:`ENTRY_POINT_GROUP` (``[project.entry-points."twolip.games"] MyTask =
  "my_pkg.my_task:MyTask"`` in its ``pyproject.toml``), found by every twolip process, the
  workers of a sweep included.
- :func:`get_game` returns the shared game object of a name; :func:`task_names` lists them all,
  and :func:`resolve_task` reads a name typed by a person (any case; a near miss is answered
  with the nearest names).

Every task is also a gymnasium environment, ``twolip/<Name>-v0``.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import re
import sys
import threading
import types
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from twolip.errors import RegistrationError, UnknownTaskError

if TYPE_CHECKING:
    from importlib.machinery import ModuleSpec

    from twolip.games.base import Game

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "twolip.games"
"""Entry-point group through which installed packages declare their games."""

BUILT_IN: dict[str, str] = {
    "TwoPileNim": "twolip.games.twopilenim:TwoPileNim",
    "CheckmateTactic": "twolip.games.checkmatetactic:CheckmateTactic",
    "StopTheFall": "twolip.games.stopthefall:StopTheFall",
    "ReachForTheStar": "twolip.games.reachforthestar:ReachForTheStar",
    "Chase": "twolip.games.chase:Chase",
    "ReachTheCorner": "twolip.games.reachthecorner:ReachTheCorner",
}
"""The games twolip ships: the paper's five, then ReachTheCorner, its transfer task."""

PAPER_TASKS: tuple[str, ...] = tuple(BUILT_IN)[:5]
"""The five tasks of the paper's experiments."""

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}")
_TARGET = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")


@dataclass(frozen=True)
class GameSpec:
    """How a task's game is found: its name, where its class is and who declared it."""

    name: str
    target: str
    """``"module:Class"``; for a class registered directly, its import path (which may not be
    importable: a class defined in ``__main__`` or inside a function)."""
    origin: str
    """"built-in", "entry point of <package>" or "registered"."""
    cls: type[Game] | None = None
    """The class itself, when it was registered as a class."""

    @property
    def importable(self) -> bool:
        """Whether another process can import the class by :attr:`target` (sweep workers)."""
        module, _, qualname = self.target.partition(":")
        return module != "__main__" and "<locals>" not in qualname


class _Registry:
    def __init__(self) -> None:
        self.specs: dict[str, GameSpec] = {
            name: GameSpec(name, target, "built-in") for name, target in BUILT_IN.items()
        }
        self.games: dict[str, Game] = {}
        self.plugins_read = False
        self.lock = threading.RLock()

    def read_plugins(self) -> None:
        """Add the entry points of installed packages (once; nothing is imported here)."""
        if self.plugins_read:
            return
        with self.lock:
            if self.plugins_read:
                return
            self.plugins_read = True
            from importlib.metadata import entry_points

            for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
                package = ep.dist.name if ep.dist is not None else "an installed package"
                origin = f"entry point of {package}"
                try:
                    self.add(GameSpec(ep.name, ep.value.strip(), origin), replace=False)
                except RegistrationError as exc:
                    log.warning("ignoring the game %r of %s: %s", ep.name, package, exc)

    def add(self, spec: GameSpec, *, replace: bool) -> None:
        with self.lock:
            if not isinstance(spec.name, str) or not _NAME.fullmatch(spec.name):
                raise RegistrationError(
                    f"a task name must be a letter then up to 63 letters, digits or '_', got "
                    f"{spec.name!r:.80}"
                )
            if spec.cls is None and not _TARGET.fullmatch(spec.target):
                raise RegistrationError(
                    f"task {spec.name}: expected a target 'module:Class' or a Game subclass, got "
                    f"{spec.target!r:.80}"
                )
            old = self.specs.get(spec.name)
            if old is not None and not replace:
                same_class = old.cls is None or spec.cls is None or old.cls is spec.cls
                if old.target == spec.target and same_class:
                    return  # the same class again (by its import path, or itself)
                raise RegistrationError(
                    f"task {spec.name} is already registered ({old.origin}: {old.target}); "
                    "choose another name, or pass replace=True to register(...)"
                )
            twin = next(
                (n for n in self.specs if n.lower() == spec.name.lower() and n != spec.name),
                None,
            )
            if twin is not None:
                raise RegistrationError(
                    f"task {spec.name} differs from the registered task {twin} only by case; "
                    "names on the command line are read in any case, so choose another name"
                )
            self.specs[spec.name] = spec
            self.games.pop(spec.name, None)
            _register_env(spec.name)

    def load(self, name: str) -> Game:
        with self.lock:
            game = self.games.get(name)
            if game is not None:
                return game
            spec = self.specs.get(name)
            if spec is None:
                self.read_plugins()
                spec = self.specs.get(name)
            if spec is None:
                raise UnknownTaskError(name, task_names())
            cls = spec.cls if spec.cls is not None else _import(spec)
            try:
                game = cls(name=name)
            except RegistrationError:
                raise
            except Exception as exc:
                raise RegistrationError(
                    f"task {name} ({spec.origin}): {spec.target}() failed: "
                    f"{type(exc).__name__}: {exc}"
                ) from exc
            self.games[name] = game
            return game


def _import(spec: GameSpec) -> type[Game]:
    from twolip.games.base import Game

    module_name, _, attr = spec.target.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except Exception as exc:  # a broken package fails to import in any way
        raise RegistrationError(
            f"task {spec.name} ({spec.origin}) cannot be loaded from {spec.target}: "
            f"{type(exc).__name__}: {exc}; fix or reinstall the package that declares it"
        ) from None
    if not (isinstance(obj, type) and issubclass(obj, Game)):
        raise RegistrationError(
            f"task {spec.name} ({spec.origin}): {spec.target} is a {type(obj).__name__}, not a "
            "subclass of twolip.games.Game"
        )
    return obj


_REGISTRY = _Registry()


def register(name: str, target: str | type[Game], *, replace: bool = False) -> None:
    """Make ``target`` (a :class:`~twolip.games.Game` subclass, or ``"module:Class"`` imported
    on first use) the game of task ``name``, everywhere a built-in task is known: the CLI,
    sweeps, models, instance files and gymnasium (``twolip/<name>-v0``).

    Registering the same target twice is harmless; another target under a taken name needs
    ``replace=True``. Sweep workers in other processes find a registered class by its import
    path, so define it in an importable module (not in ``__main__``) to sweep it there, or
    declare it as an entry point.
    """
    from twolip.games.base import Game

    if isinstance(target, type):
        if not issubclass(target, Game):
            raise RegistrationError(
                f"task {name}: {target.__name__} is not a subclass of twolip.games.Game"
            )
        spec = GameSpec(name, f"{target.__module__}:{target.__qualname__}", "registered", target)
    elif isinstance(target, str):
        spec = GameSpec(name, target.strip(), "registered")
    else:
        raise RegistrationError(
            f"task {name}: expected a Game subclass or a 'module:Class' string, got "
            f"{type(target).__name__}"
        )
    _REGISTRY.read_plugins()
    _REGISTRY.add(spec, replace=replace)


def unregister(name: str) -> None:
    """Forget a task registered with :func:`register` (built-in tasks and entry points stay)."""
    with _REGISTRY.lock:
        spec = _REGISTRY.specs.get(name)
        if spec is None or spec.origin != "registered":
            raise RegistrationError(f"task {name} was not registered with register()")
        del _REGISTRY.specs[name]
        _REGISTRY.games.pop(name, None)
        gymnasium = _loaded_gymnasium()
        if gymnasium is not None:
            gymnasium.registry.pop(env_id(name), None)


def get_game(name: str) -> Game:
    """The game object of task ``name`` (one shared, stateless instance per task); the name is
    exact, see :func:`resolve_task` for one a person typed."""
    if not isinstance(name, str):
        raise UnknownTaskError(repr(name), task_names())
    return _REGISTRY.load(name)


def task_names() -> tuple[str, ...]:
    """Every task: the built-in ones, then those of installed packages, then those registered."""
    _REGISTRY.read_plugins()
    rank = {"built-in": 0, "registered": 2}
    specs = list(_REGISTRY.specs.values())
    return tuple(s.name for s in sorted(specs, key=lambda s: rank.get(s.origin, 1)))


def resolve_task(text: str) -> str:
    """The registered name a person meant: exact, or the one name equal to ``text`` in another
    case (``chase`` is Chase); anything else is an :class:`UnknownTaskError` with the nearest
    names."""
    names = task_names()
    if text in names:
        return text
    folded = [n for n in names if n.lower() == str(text).lower()]
    if len(folded) == 1:
        return folded[0]
    raise UnknownTaskError(text, names)


def game_spec(name: str) -> GameSpec:
    """How task ``name`` is found (:class:`GameSpec`)."""
    _REGISTRY.read_plugins()
    try:
        return _REGISTRY.specs[name]
    except KeyError:
        raise UnknownTaskError(name, task_names()) from None


def registered_targets() -> dict[str, str]:
    """The tasks :func:`register` added in this process, as name -> ``"module:Class"``: what a
    worker process needs to know them too (see :func:`register_targets`)."""
    with _REGISTRY.lock:
        return {s.name: s.target for s in _REGISTRY.specs.values() if s.origin == "registered"}


def unimportable_tasks(names: list[str]) -> list[str]:
    """Those of ``names`` registered as classes another process cannot import."""
    return [n for n in names if not game_spec(n).importable]


def register_targets(targets: dict[str, str]) -> None:
    """Register, in a worker, the tasks :func:`registered_targets` listed in its parent (a
    name this process already knows by the same target is left as it is)."""
    for name, target in targets.items():
        known = _REGISTRY.specs.get(name)
        if known is not None and known.target == target:
            continue
        register(name, target, replace=known is not None and known.origin == "registered")


def env_id(name: str) -> str:
    """The gymnasium id of task ``name``."""
    return f"twolip/{name}-v0"


def _loaded_gymnasium() -> Any:
    """The gymnasium module if it has been imported (and finished importing), else None."""
    module = sys.modules.get("gymnasium")
    return module if module is not None and hasattr(module, "register") else None


def _register_env(name: str) -> None:
    """Task ``name`` as a gymnasium id, now if gymnasium is imported; else when it is (see
    :func:`register_envs`)."""
    gymnasium = _loaded_gymnasium()
    if gymnasium is None:
        return
    eid = env_id(name)
    if eid not in gymnasium.registry:
        gymnasium.register(
            id=eid,
            entry_point="twolip.games.env:GridGameEnv",
            max_episode_steps=None,
            kwargs={"task": name},
        )


def register_envs() -> None:
    """Register every known task with gymnasium (built-in and installed ones; ``register``
    adds its own): now if gymnasium is imported, else right after it is, so that importing
    twolip (and every ``twolip`` command) does not pay for gymnasium's import."""
    if _loaded_gymnasium() is None:
        if not any(isinstance(f, _RegisterWhenImported) for f in sys.meta_path):
            sys.meta_path.insert(0, _RegisterWhenImported())
        return
    for name in task_names():
        _register_env(name)


class _RegisterWhenImported:
    """An import hook that registers the tasks once gymnasium's own import has run, then
    steps aside: it finds gymnasium as the finders after it do, and runs :func:`register_envs`
    after the module's code. A search alone (``importlib.util.find_spec("gymnasium")``, an
    import that fails) leaves it in place for the import that follows."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: types.ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        spec = None
        for finder in list(sys.meta_path):
            find = getattr(finder, "find_spec", None)
            if finder is self or find is None:
                continue
            spec = find(fullname, path, target)
            if spec is not None:
                break
        loader = spec.loader if spec is not None else None
        run = getattr(loader, "exec_module", None)
        if run is None:
            return spec

        def exec_then_register(module: types.ModuleType) -> None:
            run(module)
            with contextlib.suppress(ValueError):  # another thread stepped it aside first
                sys.meta_path.remove(self)
            try:
                register_envs()
            except Exception as exc:  # never break the user's import of gymnasium
                log.warning("the twolip tasks could not be registered with gymnasium: %s", exc)

        loader.exec_module = exec_then_register  # type: ignore[union-attr]
        return spec
