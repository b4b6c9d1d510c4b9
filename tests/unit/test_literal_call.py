"""LiteralCall: a Python call of an entry point that asks for `literally(kid)` runs numba's
front end once per signature, not on every call (sphcli/numerics/literal_call.py)."""

import numpy as np
from numba import literally, njit
from numba.core import event

from sphcli.numerics.literal_call import LiteralCall


@njit
def _scaled_sum(kid, values):
    literally(kid)
    if kid == 0:
        return values.sum()
    return 2.0 * values.sum()


class _CompileCounter(event.Listener):
    def __init__(self):
        self.count = 0

    def on_start(self, event):
        self.count += 1

    def on_end(self, event):
        pass


def _compiles(call, *args) -> int:
    counter = _CompileCounter()
    with event.install_listener("numba:compile", counter):
        call(*args)
    return counter.count


def test_a_plain_call_re_enters_the_compiler_every_time():
    """The reason for LiteralCall: the dispatcher types kid as int64, finds no overload and
    starts compiling before `literally` redirects it, on every call."""
    values = np.arange(4.0)
    _scaled_sum(1, values)
    assert _compiles(_scaled_sum, 1, values) >= 1


def test_literal_call_compiles_once_per_signature_and_dispatches_on_the_value():
    call = LiteralCall(_scaled_sum)
    values = np.arange(4.0)
    assert call(0, values) == 6.0 and call(1, values) == 12.0
    assert _compiles(call, 0, values) == 0
    assert _compiles(call, 1, values) == 0
    # another argument type is another signature: compiled (or loaded) once, then kept
    as_float32 = values.astype(np.float32)
    assert call(1, as_float32) == 12.0
    assert _compiles(call, 1, as_float32) == 0
    assert len(call._entries) == 3
