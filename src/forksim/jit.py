"""numba compile options for forksim's compiled hot paths.

`NO_REFCOUNT` compiles a function without numba's reference counting (its private `_nrt`
target option, there since numba 0.2x). Functions that allocate nothing and keep no array
beyond the call need none, and counting costs an atomic operation per array argument of every
call: ~280 a physics step in the damper's implicit step alone, more than its arithmetic
(docs/damper.md). Such a function cannot allocate (it would not compile). Where a numba
lacks the option, the default is used: slower, the same numbers.
"""

from __future__ import annotations

import numba.core.cpu

JIT = dict(cache=True)
NO_REFCOUNT = dict(JIT, _nrt=False) if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt") else dict(JIT)
