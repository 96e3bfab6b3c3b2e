"""Fuzz harness: run one loader call on one mutated input and judge the outcome.

A loader's promise (DESIGN.md, "Errors") is that a malformed file gives lvox's own exception, naming
the file; nothing else may come out, it may not hang, and it may not allocate far more than the file
can justify. :func:`run_case` runs ``call()`` and classifies what happened; :func:`guarded` turns the
classes that break the promise into an ``AssertionError`` that describes the input.

Outcomes (:class:`Outcome.kind`):

- ``ok``: returned; ``warning``: returned (or raised) with an ``LvoxWarning``; ``lvox_error``: raised
  an ``lvox.errors.LvoxError``. These are acceptable.
- ``exception``: anything else was raised (including a non-lvox warning turned into an error).
- ``hang``: the per-case deadline (``signal.setitimer`` + ``SIGALRM``) expired. Only Python code is
  interrupted: a hang inside C code is caught by pytest-timeout or, in the campaign, by the parent's
  wall clock.
- ``memory``: the traced peak (``tracemalloc``, which sees numpy's buffers and Python's bytes) went above
  ``peak_bytes``, or an allocation failed under the address-space cap (``RLIMIT_AS`` lowered around the
  call, so that a runaway allocation fails instead of taking the machine's memory) -- also when lvox
  wrapped that ``MemoryError`` into an ``LvoxError`` or caught it and warned: with ``LVOX_MEMORY_LIMIT``
  set low for the call, the loaders' memory guard should have refused the size before allocating it.
- ``crash``: only with ``isolate=True`` (the call runs in a forked child): the child died of a signal.

Mutators are plain data (tuples), drawn either by hypothesis strategies (the test suite) or by a
``random.Random`` (the campaign) from the same grammar, and applied by :func:`mutate_bytes`,
:func:`mutate_json` and :func:`mutate_text`.
"""

from __future__ import annotations

import base64
import contextlib
import copy
import itertools
import json
import os
import pickle
import re
import resource
import select
import signal
import threading
import time
import traceback
import tracemalloc
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

from lvox.errors import LvoxError, LvoxWarning

MiB = 2**20
GiB = 2**30
#: Traced bytes one case may peak at (seeds are a few KB; a loader may need a few times its output).
DEFAULT_PEAK_BYTES = 256 * MiB
#: LVOX_MEMORY_LIMIT during a case: the memory guard must refuse anything declared bigger.
DEFAULT_LVOX_LIMIT = 64 * MiB
#: Address space a case may add to the process before allocations fail (catches C allocations too).
DEFAULT_ADDRESS_MARGIN = int(1.5 * GiB)

ACCEPTED = ("ok", "warning", "lvox_error")
FAILURES = ("exception", "hang", "memory", "crash")


@dataclass
class Outcome:
    """What one call did."""

    kind: str
    detail: str = ""
    exc_type: str = ""
    seconds: float = 0.0
    peak_bytes: int = 0
    lvox_warnings: list[str] = field(default_factory=list)
    other_warnings: list[str] = field(default_factory=list)
    traceback: str = ""

    @property
    def failed(self) -> bool:
        return self.kind in FAILURES

    def signature(self) -> str:
        """A key that groups the same defect: kind, exception type and the message with numbers and
        paths blanked."""
        msg = re.sub(r"/[^\s:'\"]+", "<path>", self.detail)
        msg = re.sub(r"0x[0-9a-fA-F]+|\d+(\.\d+)?(e[-+]?\d+)?", "N", msg)
        return f"{self.kind}:{self.exc_type}:{msg[:160]}"


class _Deadline(BaseException):
    """Raised by the SIGALRM handler; a BaseException so that ``except Exception`` in lvox does not
    turn a hang into an ordinary error."""


# ------------------------------------------------------------------------------------------ running


def _vm_size() -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


@contextlib.contextmanager
def _address_cap(margin: int | None):
    """Lowers the soft RLIMIT_AS to the current address space + ``margin`` and restores it."""
    vm = _vm_size() if margin else None
    if vm is None:
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = vm + int(margin)
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    changed = soft == resource.RLIM_INFINITY or cap < soft
    if changed:
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        if changed:
            resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@contextlib.contextmanager
def _env(name: str, value: str | None):
    old = os.environ.get(name)
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


@contextlib.contextmanager
def _traced_peak(out: dict):
    """Measures the traced peak (bytes above what was traced at the start) into ``out["peak"]``."""
    started = not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    tracemalloc.reset_peak()
    try:
        yield
    finally:
        out["peak"] = max(0, tracemalloc.get_traced_memory()[1] - base)
        if started:
            tracemalloc.stop()


class _Alarm:
    """A per-case deadline on ITIMER_REAL that leaves an outer user of SIGALRM (pytest-timeout's
    signal method) as it found it: its handler is restored and its timer re-armed with what was left."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.fired = False
        self.outer_expired = False
        self.active = seconds is not None and seconds > 0 and threading.current_thread() is threading.main_thread()

    def _handler(self, signum, frame):
        self.fired = True
        raise _Deadline()

    def __enter__(self):
        if not self.active:
            return self
        self._prev_handler = signal.getsignal(signal.SIGALRM)
        self._prev_delay, self._prev_interval = signal.getitimer(signal.ITIMER_REAL)
        self._start = time.monotonic()
        delay = self.seconds
        self._outer_first = 0 < self._prev_delay < delay
        if self._outer_first:
            delay = self._prev_delay
        signal.signal(signal.SIGALRM, self._handler)
        signal.setitimer(signal.ITIMER_REAL, delay)
        return self

    def cancel(self):
        if self.active:
            signal.setitimer(signal.ITIMER_REAL, 0)

    def __exit__(self, *exc):
        if not self.active:
            return False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, self._prev_handler if self._prev_handler is not None else signal.SIG_DFL)
        if self._prev_delay > 0:
            left = self._prev_delay - (time.monotonic() - self._start)
            self.outer_expired = left <= 0 or (self.fired and self._outer_first)
            # An outer deadline that has passed fires at once, in its own handler.
            signal.setitimer(signal.ITIMER_REAL, max(left, 1e-6), self._prev_interval)
        return False


def _memory_in_chain(e: BaseException) -> bool:
    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        # A MemoryError that is also an LvoxError (MemoryLimitError) is the guard's refusal, not a failure.
        if isinstance(e, MemoryError) and not isinstance(e, LvoxError):
            return True
        e = e.__cause__ or e.__context__
    return False


def _short_tb(e: BaseException, limit: int = 6) -> str:
    return "".join(traceback.format_exception(type(e), e, e.__traceback__, limit=-limit))


def run_case(call: Callable[[], Any], *, seconds: float | None = 5.0, peak_bytes: int = DEFAULT_PEAK_BYTES,
             memory_limit: int | None = DEFAULT_LVOX_LIMIT,
             address_margin: int | None = DEFAULT_ADDRESS_MARGIN) -> Outcome:
    """Runs ``call()`` in this process under a deadline, a traced-memory peak and an address-space cap,
    with ``LVOX_MEMORY_LIMIT=memory_limit``; returns the classified :class:`Outcome` (never raises, but
    for KeyboardInterrupt)."""
    mem: dict = {}
    start = time.perf_counter()
    out = Outcome("ok")
    alarm = _Alarm(seconds)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LvoxWarning)
        try:
            with _env("LVOX_MEMORY_LIMIT", None if memory_limit is None else str(int(memory_limit))), \
                    _traced_peak(mem), _address_cap(address_margin), alarm:
                try:
                    call()
                finally:
                    alarm.cancel()
        except KeyboardInterrupt:
            raise
        except _Deadline:
            out = Outcome("hang", f"no result after {seconds} s", "Deadline")
        except LvoxError as e:
            if _memory_in_chain(e):
                out = Outcome("memory", f"an allocation failed under the address-space cap and lvox reported it as "
                              f"{type(e).__name__}: {e}", type(e).__name__, traceback=_short_tb(e))
            else:
                out = Outcome("lvox_error", str(e), type(e).__name__)
        except LvoxWarning as e:
            out = Outcome("warning", str(e), type(e).__name__)
        except MemoryError as e:
            out = Outcome("memory", f"MemoryError: {e}", "MemoryError", traceback=_short_tb(e))
        except BaseException as e:  # noqa: BLE001 -- anything else breaks the promise (SystemExit too)
            out = Outcome("exception", f"{type(e).__name__}: {e}"[:2000], type(e).__qualname__,
                          traceback=_short_tb(e))
    out.seconds = time.perf_counter() - start
    out.peak_bytes = int(mem.get("peak", 0))
    if alarm.fired and out.kind != "hang":  # lvox swallowed the deadline
        out = Outcome("hang", f"no result after {seconds} s (the deadline was caught inside the call and it went "
                      f"on: {out.kind} {out.detail[:200]})", "Deadline", out.seconds, out.peak_bytes)
    if alarm.outer_expired and out.kind == "hang":
        out.detail += " (the test's own timeout expired first)"
    if out.kind in ACCEPTED and out.peak_bytes > peak_bytes:
        out = Outcome("memory", f"traced peak {out.peak_bytes / MiB:.1f} MiB above the bound of {peak_bytes / MiB:.0f} "
                      f"MiB (then: {out.kind} {out.detail[:200]})", "Peak", out.seconds, out.peak_bytes)
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"
        (out.lvox_warnings if issubclass(w.category, LvoxWarning) else out.other_warnings).append(text[:500])
    swallowed = next((w for w in out.lvox_warnings if re.search(r"\bMemoryError\b", w)), None)
    if out.kind in ACCEPTED and swallowed:  # lvox caught a failed allocation and went on with a warning
        out = Outcome("memory", f"an allocation failed under the address-space cap and lvox warned: {swallowed}",
                      "MemoryErrorWarned", out.seconds, out.peak_bytes, out.lvox_warnings, out.other_warnings)
    if out.kind == "ok" and out.lvox_warnings:
        out.kind = "warning"
    return out


def run_isolated(call: Callable[[], Any], *, seconds: float | None = 5.0, **kw) -> Outcome:
    """As :func:`run_case`, in a forked child, so that a crash in C code (a decoder, VTK, ITK) becomes a
    ``crash`` outcome instead of killing the caller; the parent's wall clock catches hangs in C code."""
    r, w = os.pipe()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # "multi-threaded process, fork() may deadlock"
        pid = os.fork()
    if pid == 0:  # child
        code = 0
        try:
            os.close(r)
            import faulthandler

            faulthandler.disable()  # the parent reports the signal; no traceback dump into the test output
            signal.signal(signal.SIGALRM, signal.SIG_DFL)
            signal.setitimer(signal.ITIMER_REAL, 0)
            out = run_case(call, seconds=seconds, **kw)
            data = pickle.dumps(out.__dict__)
            with os.fdopen(w, "wb") as f:
                f.write(data)
        except BaseException:  # noqa: BLE001
            code = 3
        finally:
            os._exit(code)
    os.close(w)
    chunks: list[bytes] = []
    wall = (seconds or 30.0) * 2 + 5.0
    deadline = time.monotonic() + wall
    with os.fdopen(r, "rb") as f:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return Outcome("hang", f"no result after {wall:.0f} s of wall time (killed; stuck outside Python?)",
                               "WallTimeout", wall)
            ready, _, _ = select.select([f], [], [], min(left, 0.5))
            if ready:
                chunk = os.read(f.fileno(), 1 << 20)
                if not chunk:
                    break
                chunks.append(chunk)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        name = signal.Signals(os.WTERMSIG(status)).name
        return Outcome("crash", f"the child died of signal {os.WTERMSIG(status)} ({name})", name)
    if not chunks:
        return Outcome("crash", f"the child exited with status {os.waitstatus_to_exitcode(status)} and no result",
                       "Exit")
    return Outcome(**pickle.loads(b"".join(chunks)))


def guarded(call: Callable[[], Any], *, seconds: float = 5.0, peak_bytes: int = DEFAULT_PEAK_BYTES,
            memory_limit: int | None = DEFAULT_LVOX_LIMIT, describe: str | Callable[[], str] | None = None,
            isolate: bool = False, address_margin: int | None = DEFAULT_ADDRESS_MARGIN) -> Outcome:
    """Runs ``call()`` (see :func:`run_case`) and returns its Outcome when acceptable (a return, an
    LvoxError, an LvoxWarning); raises AssertionError naming the input (``describe``) otherwise."""
    runner = run_isolated if isolate else run_case
    out = runner(call, seconds=seconds, peak_bytes=peak_bytes, memory_limit=memory_limit,
                 address_margin=address_margin)
    if out.failed:
        what = describe() if callable(describe) else (describe or "(input not described)")
        raise AssertionError(f"{out.kind}: {out.detail}\n--- input ---\n{what}\n--- traceback ---\n{out.traceback}")
    return out


# ------------------------------------------------------------------------------------------ grammar
#
# A "source" draws integers and choices; the hypothesis one wraps ``draw`` (tests), the random one a
# ``random.Random`` (campaign). The grammar below is written once against it.


class RandomSource:
    def __init__(self, rng):
        self.rng = rng

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)

    def choice(self, seq):
        return seq[self.rng.randrange(len(seq))]

    def boolean(self, p: float = 0.5) -> bool:
        return self.rng.random() < p


class HypothesisSource:
    def __init__(self, draw):
        from hypothesis import strategies as st

        self.draw, self.st = draw, st

    def integer(self, lo: int, hi: int) -> int:
        return self.draw(self.st.integers(lo, hi))

    def choice(self, seq):
        return self.draw(self.st.sampled_from(seq))

    def boolean(self, p: float = 0.5) -> bool:
        # True with probability p; shrinks towards False.
        return self.draw(self.st.integers(0, 99)) >= round((1.0 - p) * 100)


#: Byte strings that break parsers: zero, all ones, sign edges, and numbers as ASCII.
INTERESTING_BYTES = (
    b"\x00", b"\xff", b"\x7f", b"\x80", b"\x00\x00", b"\xff\xff", b"\xff\x7f", b"\x00\x80",
    b"\xff\xff\xff\xff", b"\xff\xff\xff\x7f", b"\x00\x00\x00\x80", b"\xff" * 8, b"\x00" * 8,
    b"99999999999", b"-1", b"nan", b"inf", b"-inf", b"1e308", b"-1e308", b"0", b"-0", b"4294967296",
    b"18446744073709551616", b"1e-320", b"\n", b"\r\n", b" ", b"\"", b"\\", b"{", b"[", b"%", b"\xc3\x28",
)
#: Numbers that break validators: signs, zero, huge and tiny, non-finite, integer edges, a bool.
EXTREME_NUMBERS = (0, -0.0, -1, 1, 0.5, -0.5, 1e308, -1e308, 1e-308, 5e-324, 2**31, 2**31 - 1, -2**31, 2**32,
                   2**53 + 1, 2**63, 2**64, -2**63 - 1, 10**30, 10**400, 99999999999, float("nan"), float("inf"),
                   float("-inf"), True, False, 1e6, 65536, 16385, 256)
EXTREME_TEXT_NUMBERS = ("0", "-0", "-1", "1", "0.5", "1e308", "-1e308", "1e-320", "2147483648", "4294967296",
                        "9223372036854775808", "18446744073709551616", "99999999999", "1" + "0" * 400, "nan", "NaN",
                        "inf", "-inf", "Infinity", "1e", "--1", "0x10", "1,5", "", "65536", "100000")
STRANGE_VALUES: tuple = (None, True, "", "x" * 5000, "\x00", "../../../../../../etc/passwd", "/dev/zero", "~",
                         [], {}, [[[]]], {"": None}, [0] * 5000, "1e308", "nan", "-1", "\u00e9\ud7ff")


def draw_byte_ops(src, *, max_ops: int = 4, header: int | None = None, header_share: float = 0.8) -> list[tuple]:
    """Byte-level ops: ``(kind, in_header, position, ...)``; positions are taken modulo the file length
    (or the header length when ``in_header``)."""
    ops = []
    for _ in range(src.integer(1, max_ops)):
        kind = src.choice(("flip", "overwrite", "truncate", "duplicate", "insert", "delete", "zero"))
        in_header = header is not None and src.boolean(header_share)
        pos = src.integer(0, 2**20)
        if kind == "flip":
            ops.append((kind, in_header, pos, src.integer(0, 7)))
        elif kind in ("overwrite", "insert"):
            ops.append((kind, in_header, pos, src.choice(INTERESTING_BYTES)))
        elif kind == "truncate":
            ops.append((kind, in_header, pos))
        elif kind == "duplicate":
            ops.append((kind, in_header, pos, src.integer(1, 512), src.integer(0, 2**20)))
        else:  # delete, zero
            ops.append((kind, in_header, pos, src.integer(1, 64)))
    return ops


def mutate_bytes(data: bytes, ops: list[tuple], *, header: int | None = None) -> bytes:
    """Applies :func:`draw_byte_ops` ops in order."""
    b = bytearray(data)
    for op in ops:
        kind, in_header, pos = op[:3]
        span = len(b) if not (in_header and header) else min(header, len(b))
        if span == 0:
            if kind == "insert":
                b[0:0] = op[3]
            continue
        p = pos % span
        if kind == "flip":
            b[p] ^= 1 << op[3]
        elif kind == "overwrite":
            b[p:p + len(op[3])] = op[3]
        elif kind == "insert":
            b[p:p] = op[3]
        elif kind == "truncate":
            del b[p:]
        elif kind == "duplicate":
            chunk = bytes(b[p:p + op[3]])
            dest = op[4] % (len(b) + 1)
            b[dest:dest] = chunk
        elif kind == "delete":
            del b[p:p + op[3]]
        elif kind == "zero":
            b[p:p + op[3]] = bytes(len(b[p:p + op[3]]))
    return bytes(b)


_NUMBER_TOKEN = re.compile(rb"(?<![A-Za-z_])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def draw_text_ops(src, *, max_ops: int = 3) -> list[tuple]:
    """Token/line ops for text formats (OBJ, PLY and STL ascii, NRRD/MHA headers, JSON text)."""
    ops = []
    for _ in range(src.integer(1, max_ops)):
        kind = src.choice(("number", "number", "number", "line_dup", "line_delete", "line_swap", "line_repeat"))
        if kind == "number":
            ops.append((kind, src.integer(0, 2**16), src.choice(EXTREME_TEXT_NUMBERS)))
        elif kind == "line_repeat":
            ops.append((kind, src.integer(0, 2**16), src.choice((2, 10, 1000))))
        else:
            ops.append((kind, src.integer(0, 2**16), src.integer(0, 2**16)))
    return ops


def mutate_text(data: bytes, ops: list[tuple], *, limit: int | None = None) -> bytes:
    """Applies :func:`draw_text_ops` ops; ``limit`` keeps number edits within the first ``limit`` bytes
    (a text header before binary data)."""
    for kind, a, b in ops:
        if kind == "number":
            matches = [m for m in _NUMBER_TOKEN.finditer(data) if limit is None or m.end() <= limit]
            if matches:
                m = matches[a % len(matches)]
                data = data[:m.start()] + b.encode() + data[m.end():]
            continue
        lines = data.split(b"\n")
        if limit is not None:  # line edits stay in the header too
            head_lines = data[:limit].count(b"\n")
            n = max(1, head_lines)
        else:
            n = len(lines)
        i = a % n
        if kind == "line_dup":
            lines.insert(i, lines[i])
        elif kind == "line_delete":
            del lines[i]
        elif kind == "line_swap":
            j = b % n
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "line_repeat":
            lines[i:i + 1] = [lines[i]] * b
        data = b"\n".join(lines)
    return data


# JSON: nodes are addressed by their index in a depth-first walk.


def _nodes(value):
    """(parent, key, node) triples in depth-first order (parent None for the root), without recursion
    and without per-node paths (a nested op may go 100000 deep)."""
    stack = [(None, None, value)]
    while stack:
        parent, key, node = stack.pop()
        yield parent, key, node
        if isinstance(node, dict):
            stack.extend((node, k, v) for k, v in reversed(list(node.items())))
        elif isinstance(node, list):
            stack.extend((node, i, v) for i, v in reversed(list(enumerate(node))))


def draw_json_ops(src, *, max_ops: int = 3) -> list[tuple]:
    """Structured JSON ops: ``("number" | "string_to_number" | "replace" | "delete_key" | "nest" |
    "duplicate_item" | "add_key" | "empty", node_index, argument)``."""
    ops = []
    for _ in range(src.integer(1, max_ops)):
        kind = src.choice(("number", "number", "string_to_number", "replace", "delete_key", "delete_key", "nest",
                           "duplicate_item", "add_key", "empty"))
        node = src.integer(0, 2**16)
        if kind in ("number", "string_to_number"):
            ops.append((kind, node, src.choice(EXTREME_NUMBERS)))
        elif kind == "replace":
            ops.append((kind, node, src.choice(STRANGE_VALUES)))
        elif kind == "nest":
            ops.append((kind, node, src.choice((2, 50, 199, 201, 1000, 100000))))
        elif kind == "duplicate_item":
            ops.append((kind, node, src.choice((1, 10, 1000))))
        elif kind == "add_key":
            ops.append((kind, node, src.choice(("extra", "__proto__", "lvox_scene", "path", "dims", ""))))
        else:
            ops.append((kind, node, None))
    return ops


def mutate_json(value: Any, ops: list[tuple]) -> Any:
    """Applies :func:`draw_json_ops` ops to a copy of a parsed JSON value."""
    value = copy.deepcopy(value)
    for kind, node, arg in ops:
        nodes = list(itertools.islice(_nodes(value), _MAX_NODES))
        if kind == "number":
            nodes = [n for n in nodes if isinstance(n[2], (int, float)) and not isinstance(n[2], bool)] or nodes
        elif kind == "string_to_number":
            nodes = [n for n in nodes if isinstance(n[2], str)] or nodes
        elif kind in ("delete_key", "add_key"):
            nodes = [n for n in nodes if isinstance(n[2], dict)] or nodes
        elif kind == "duplicate_item":
            nodes = [n for n in nodes if isinstance(n[2], list) and n[2]] or nodes
        parent, key, target = nodes[node % len(nodes)]
        new: Any = _KEEP
        if kind in ("number", "string_to_number", "replace"):
            new = copy.deepcopy(arg)
        elif kind == "nest":
            new = target
            for _ in range(arg):
                new = [new]
        elif kind == "delete_key" and isinstance(target, dict) and target:
            keys = list(target)
            del target[keys[node % len(keys)]]
        elif kind == "add_key" and isinstance(target, dict):
            target[arg] = 1
        elif kind == "duplicate_item" and isinstance(target, list) and target:
            # Shared, not copied: the item may be nested deeply.
            target.extend([target[0]] * max(0, min(arg, _MAX_ITEMS - len(target))))
        elif kind == "empty":
            new = type(target)() if isinstance(target, (dict, list, str)) else None
        if new is not _KEEP:
            if parent is None:
                value = new
            else:
                parent[key] = new
    return value


_KEEP = object()
# Bounds on the mutated document itself (shared items repeated by "duplicate_item" multiply).
_MAX_NODES = 100_000
_MAX_ITEMS = 10_000
_MAX_JSON_CHARS = 8 * 2**20


def dump_json(value: Any) -> bytes:
    """JSON text of a mutated value: NaN/Infinity as Python writes them; any depth (no recursion)."""
    out: list[str] = []
    stack: list = [value]
    chains: dict[int, tuple[int, list]] = {}
    size = 0
    while stack:
        if size > _MAX_JSON_CHARS:  # shared items can make a document huge: cut it (as a truncated file)
            break
        item = stack.pop()
        if isinstance(item, _Raw):
            out.append(item.text)
        elif isinstance(item, (dict, list)) and all(isinstance(v, _SCALARS) for v in
                                                     (item.values() if isinstance(item, dict) else item)):
            out.append(json.dumps(item, allow_nan=True))  # flat: at C speed
        elif isinstance(item, dict):
            out.append("{")
            parts: list = []
            for i, (k, v) in enumerate(item.items()):
                parts += [_Raw(("," if i else "") + json.dumps(str(k)) + ": "), v]
            stack.append(_Raw("}"))
            stack.extend(reversed(parts))
        elif isinstance(item, list) and len(item) == 1 and isinstance(item[0], list):
            # A chain of one-item lists (a "nest" op, maybe shared by "duplicate_item"): write it at once.
            if id(item) not in chains:
                depth, inner = 0, item
                while isinstance(inner, list) and len(inner) == 1 and isinstance(inner[0], list):
                    depth, inner = depth + 1, inner[0]
                chains[id(item)] = (depth, inner)
            depth, inner = chains[id(item)]
            out.append("[" * depth)
            stack.append(_Raw("]" * depth))
            stack.append(inner)
        elif isinstance(item, list):
            out.append("[")
            parts = []
            for i, v in enumerate(item):
                parts += ([_Raw(",")] if i else []) + [v]
            stack.append(_Raw("]"))
            stack.extend(reversed(parts))
        else:
            out.append(json.dumps(item, allow_nan=True))
        size += len(out[-1]) if out else 0
    return "".join(out).encode()


_SCALARS = (str, int, float, bool, type(None))


class _Raw:
    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text


# --------------------------------------------------------------------------------------- describing


def show_bytes(data: bytes, *, limit: int = 6000) -> str:
    """Bytes for a failure message: the base64 of the whole file when small, else its head."""
    if len(data) <= limit:
        return f"{len(data)} bytes, base64: {base64.b64encode(data).decode()}"
    return f"{len(data)} bytes; first 512 as base64: {base64.b64encode(data[:512]).decode()}"


def finite_repr(ops) -> str:
    """repr() of ops, with long byte strings and values cut."""
    text = repr(ops)
    return text if len(text) < 3000 else text[:3000] + "..."


__all__ = [
    "ACCEPTED", "DEFAULT_ADDRESS_MARGIN", "DEFAULT_LVOX_LIMIT", "DEFAULT_PEAK_BYTES", "FAILURES", "HypothesisSource",
    "Outcome", "RandomSource", "draw_byte_ops", "draw_json_ops", "draw_text_ops", "dump_json", "finite_repr",
    "guarded", "mutate_bytes", "mutate_json", "mutate_text", "run_case", "run_isolated", "show_bytes",
]
