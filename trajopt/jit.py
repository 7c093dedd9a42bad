"""Compiled functions that import numba only when first used.

``import numba`` alone takes most of a second, and a ``vectorize`` with signatures compiles (or
loads its cache) where it is declared. The decorators here declare a compiled function without
either: :func:`njit` and :func:`vectorize` take numba's own arguments and return a
:class:`LazyDispatcher`, which builds ``numba.njit(**options)(func)`` (or the ufunc) the first
time it is called, asked for an attribute, or met by numba while compiling another function.
The compiled code, its on-disk cache (keyed on the function's file, name and line, as before)
and the numbers are the same as with numba's decorators applied directly.

Compiled callers resolve a lazy callee through ``_numba_type_`` (numba's hook for objects
standing in for a dispatcher) and through ``targetoptions``/``py_func`` (what numba's inliner
reads), so ``inline="always"`` keeps inlining. When one is built, the lazy functions its code
names are swapped for their dispatchers in its module's globals, ``nb``/``numba`` is bound there
if its body uses it (``nb.prange``) and the module did not import it, and it replaces itself
under its own name, so later calls go to numba directly.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from types import CodeType
from typing import Any

__all__ = ["njit", "vectorize", "LazyDispatcher", "load_numba"]

_LOCK = threading.RLock()
#: names under which a compiled body may refer to numba (``nb.prange``) without its module importing it
_NUMBA_ALIASES = frozenset({"nb", "numba"})


def load_numba() -> Any:
    """The ``numba`` module, imported on the first call."""
    import numba as nb

    return nb


def _names(code: CodeType) -> Iterator[str]:
    """Global names a code object and the code objects nested in it refer to."""
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, CodeType):
            yield from _names(const)


class LazyDispatcher:
    """A compiled function, built by numba on first use.

    Parameters
    ----------
    func : callable
        The Python function to compile.
    build : callable
        ``build(numba, func) -> dispatcher``: applies the numba decorator
        (``numba.njit(**options)``, ``numba.vectorize(signatures, **options)``) to ``func``.
    """

    def __init__(self, func: Callable[..., Any], build: Callable[[Any, Callable[..., Any]], Any]) -> None:
        self.__wrapped__ = func
        self.__name__ = func.__name__
        self.__qualname__ = func.__qualname__
        self.__doc__ = func.__doc__
        self.__module__ = func.__module__
        self._build = build
        self._dispatcher: Any = None

    def dispatcher(self) -> Any:
        """The numba dispatcher (or ufunc), built on the first call."""
        if self._dispatcher is None:
            with _LOCK:
                if self._dispatcher is None:
                    func = self.__wrapped__
                    env = func.__globals__
                    for name in set(_names(func.__code__)):
                        value = env.get(name)
                        if isinstance(value, LazyDispatcher) and value is not self:
                            env[name] = value.dispatcher()
                        elif value is None and name in _NUMBA_ALIASES:
                            env[name] = load_numba()  # ``nb.prange`` in the compiled body
                    built = self._build(load_numba(), func)
                    if env.get(func.__name__) is self:
                        env[func.__name__] = built
                    self._dispatcher = built
        return self._dispatcher

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.dispatcher()(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("_build", "_dispatcher"):
            raise AttributeError(name)
        return getattr(self.dispatcher(), name)

    @property
    def _numba_type_(self) -> Any:
        """The numba type of the dispatcher, so compiled callers can call this one."""
        return self.dispatcher()._numba_type_

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        """Pickled by reference (module and name), as numba pickles its dispatchers."""
        return _lookup, (self.__module__, self.__qualname__)

    def __repr__(self) -> str:
        state = "compiled" if self._dispatcher is not None else "not yet compiled"
        return f"<lazy numba function {self.__module__}.{self.__qualname__} ({state})>"


def _lookup(module: str, qualname: str) -> Any:
    """The compiled function ``qualname`` of ``module`` (what a pickled :class:`LazyDispatcher` loads as)."""
    import importlib

    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit`` without importing numba until the function is first used.

    Used as ``@njit`` or ``@njit(cache=True, ...)`` (numba's keyword options); explicit
    signatures are not taken (they would compile where declared).
    """
    if args and callable(args[0]) and len(args) == 1 and not options:
        return LazyDispatcher(args[0], lambda nb, f: nb.njit(f))
    if args:
        raise TypeError("trajopt.jit.njit takes numba's keyword options only (no signatures)")
    return lambda func: LazyDispatcher(func, lambda nb, f: nb.njit(**options)(f))


def vectorize(signatures: list[str], **options: Any) -> Callable[[Callable[..., Any]], LazyDispatcher]:
    """``numba.vectorize(signatures, **options)``, built (compiled or read from the cache) on first use."""
    sigs = list(signatures)
    return lambda func: LazyDispatcher(func, lambda nb, f: nb.vectorize(sigs, **options)(f))
