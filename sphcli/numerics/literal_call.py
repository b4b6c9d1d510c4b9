"""Python-side calls of jitted entry points that specialise on a literal argument.

A jitted function that asks for `numba.literally(kid)` is compiled once per value of `kid`.
Called from Python with a plain int, numba types the argument as int64, finds no compiled
overload for it, runs its front end (bytecode analysis and the untyped passes of the
function and everything it inlines) until `literally` raises, and only then looks up the
literal overload: 0.1-0.4 s on every call, not once per process (a 200-particle dam break,
301 frames: 36-75 s of a 38-77 s run, cProfile, 2026-12-18). `LiteralCall` builds the
literal signature itself and keeps the entry point numba returns for it, so the front end
runs once per signature (and not at all when the on-disk cache holds the specialisation).
Calls from jitted code go to the dispatcher itself (numba passes constants as literals).
"""

from __future__ import annotations

from numba.core import types


class LiteralCall:
    """`dispatcher(*args)` with the arguments at `literal_positions` typed as literals.

    Arguments are positional only. Every call types its arguments (microseconds) so that a
    process that calls with other array layouts, dtypes or None-ed terms gets the right
    specialisation; the entry points are kept per signature."""

    def __init__(self, dispatcher, literal_positions: tuple[int, ...] = (0,)):
        self.dispatcher = dispatcher
        self.literal_positions = frozenset(literal_positions)
        self._entries: dict[tuple, object] = {}
        self.__doc__ = dispatcher.__doc__
        self.__name__ = dispatcher.__name__

    def signature(self, args) -> tuple:
        typeof = self.dispatcher.typeof_pyval
        return tuple(types.literal(a) if i in self.literal_positions else typeof(a)
                     for i, a in enumerate(args))

    def __call__(self, *args):
        sig = self.signature(args)
        entry = self._entries.get(sig)
        if entry is None:
            entry = self._entries[sig] = self.dispatcher.compile(sig)
        return entry(*args)
