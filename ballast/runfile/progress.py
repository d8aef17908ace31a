"""Progress display, in one place: bars on a terminal, plain lines in a log.

* On a terminal (the stream's ``isatty()``), `bar` draws a tqdm bar; the bars of one named
  `phase` (say the several runs that make a specimen) share one line, which starts over.
* Anywhere else (a log file, a pipe, CI) no bar is drawn: carriage returns and redrawn bars
  make a log unreadable. A named `phase` writes one line when it starts and one when it
  ends (with its duration); a bar outside any phase is a phase of its own.
* A multi-phase command (``ballast demo``: specimen, seating, load cycles, report, movie)
  declares its phases with `phases`; each bar is then labelled ``[k/n] name`` and shows the
  ETA of the whole command, and each phase's closing line in a log gives it too. The overall
  ETA weighs each phase by its declared share of the work (``weights``) and scales by the
  time spent so far.

``progress`` arguments elsewhere in the package mean: False, nothing; True, a bar on a
terminal and plain lines elsewhere; None, a bar on a terminal and nothing elsewhere.

A leaf module (stdlib only; tqdm is imported when a bar is drawn), shared by the solver
and `analysis` (docs/architecture.md).

>>> import io
>>> log = io.StringIO()
>>> with phase("settling", file=log, enabled=True):
...     with bar(100, "step", file=log, enabled=True) as b:
...         b.update(100)
>>> print(log.getvalue().replace("\\r", "<CR>"))        # doctest: +ELLIPSIS
ballast: settling ...
ballast: settling done in ... s
<BLANKLINE>
"""
from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator, Sequence
from typing import IO, Any


def on_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default stderr) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):      # no isatty, or closed
        return False


def _clock(seconds: float) -> str:
    s = int(round(max(seconds, 0.0)))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class _Plan:
    """The declared phases of a multi-phase command and how far it is."""

    def __init__(self, names: Sequence[str], weights: Sequence[float] | None, prog: str):
        self.names = list(names)
        w = [1.0] * len(self.names) if weights is None else [float(x) for x in weights]
        if len(w) != len(self.names) or min(w, default=1.0) <= 0:
            raise ValueError("phases: one positive weight per phase")
        self.weights, self.total = w, sum(w)
        self.prog = prog
        self.t0 = time.perf_counter()
        self.done = 0.0             # weight of the finished phases
        self.current: int | None = None
        self.fraction = 0.0         # of the current phase

    def label(self, name: str) -> str:
        if name in self.names:
            return f"[{self.names.index(name) + 1}/{len(self.names)}] {name}"
        return name

    def eta(self) -> float | None:
        """Seconds left for the whole command, or None before any progress."""
        w = self.weights[self.current] if self.current is not None else 0.0
        frac = (self.done + w * min(max(self.fraction, 0.0), 1.0)) / self.total
        if frac <= 0:
            return None
        elapsed = time.perf_counter() - self.t0
        return elapsed * (1.0 - frac) / frac


_PLAN: _Plan | None = None
#: the phases now running (their labels), innermost last
_PHASE: list[str] = []
#: the terminal bar of each running phase (None until its first bar): the phase's bars
#: (e.g. the several runs of a specimen's generation) reuse it, one bar line per phase
_PHASE_BAR: list[Any] = []


@contextlib.contextmanager
def phases(names: Sequence[str], weights: Sequence[float] | None = None,
           prog: str = "ballast") -> Iterator[_Plan]:
    """Declare the phases of a multi-phase command (each then run in a `phase` of that
    name); ``weights``: each phase's share of the work, for the overall ETA (default
    equal)."""
    global _PLAN
    outer, _PLAN = _PLAN, _Plan(names, weights, prog)
    try:
        yield _PLAN
    finally:
        _PLAN = outer


def _prog() -> str:
    return _PLAN.prog if _PLAN is not None else "ballast"


@contextlib.contextmanager
def phase(name: str, file: IO[str] | None = None, enabled: bool | None = True) -> Iterator[None]:
    """A named phase of a command. In a log (not a terminal) and with ``enabled`` True, one
    line when it starts and one when it ends (duration; with `phases`, the overall ETA); on a
    terminal its bars carry its name. ``enabled`` as the ``progress`` arguments (module
    docstring)."""
    plan = _PLAN
    if plan is not None and name in plan.names:
        plan.current, plan.fraction = plan.names.index(name), 0.0
    label = plan.label(name) if plan is not None else name
    stream = sys.stderr if file is None else file
    lines = enabled is True and not on_terminal(stream)
    t0 = time.perf_counter()
    if lines:
        print(f"{_prog()}: {label} ...", file=stream, flush=True)
    _PHASE.append(label)
    _PHASE_BAR.append(None)
    ok = False
    try:
        yield
        ok = True
    finally:
        _PHASE.pop()
        shared = _PHASE_BAR.pop()
        if shared is not None:
            shared.close()
        if plan is not None and plan.current is not None and plan.names[plan.current] == name:
            plan.done += plan.weights[plan.current]
            plan.current, plan.fraction = None, 0.0
        if lines:
            tail = ""
            if ok and plan is not None and plan.done < plan.total:
                eta = plan.eta()
                tail = "" if eta is None else f"; all done in about {_clock(eta)}"
            state = "done" if ok else "stopped"
            print(f"{_prog()}: {label} {state} in {time.perf_counter() - t0:.1f} s{tail}",
                  file=stream, flush=True)


class Bar:
    """A progress bar (tqdm) on a terminal, silent elsewhere; made by `bar`."""

    def __init__(self, total: int | None, unit: str, desc: str | None, file: IO[str] | None,
                 enabled: bool | None):
        self.stream = sys.stderr if file is None else file
        self.total, self.n = total, 0
        self._tqdm: Any = None
        self._shared = False        # the phase's bar: the phase closes it
        self._own_phase: contextlib.AbstractContextManager | None = None
        self._last_eta = 0.0
        if enabled is False:
            return
        if on_terminal(self.stream):
            from tqdm import tqdm
            if _PHASE and _PHASE_BAR[-1] is not None:
                # a later bar of the same phase: the phase's line starts over
                self._tqdm, self._shared = _PHASE_BAR[-1], True
                self._tqdm.reset(total=total)
                return
            label = _PHASE[-1] if _PHASE else (desc or _prog())
            self._tqdm = tqdm(total=total, unit=unit, unit_scale=True, dynamic_ncols=True,
                              desc=label, file=self.stream)
            if _PHASE:
                _PHASE_BAR[-1], self._shared = self._tqdm, True
        elif enabled is True and not _PHASE:
            # a bar outside a phase is a phase of its own: a line at its start and end
            self._own_phase = phase(desc or "working", file=self.stream, enabled=True)
            self._own_phase.__enter__()

    def update(self, n: int = 1) -> None:
        self.n += n
        if _PLAN is not None and self.total:
            _PLAN.fraction = self.n / self.total
        if self._tqdm is not None:
            self._tqdm.update(n)
            now = time.perf_counter()
            if _PLAN is not None and now - self._last_eta > 1.0:
                self._last_eta = now
                eta = _PLAN.eta()
                if eta is not None:
                    self._tqdm.set_postfix_str(f"all done in {_clock(eta)}", refresh=False)

    def set_postfix(self, **values: Any) -> None:
        """Numbers shown beside a terminal bar (nothing in a log)."""
        if self._tqdm is not None:
            self._tqdm.set_postfix(**values)

    def write(self, message: str) -> None:
        """A line of text: above the bar on a terminal, as is in a log."""
        if self._tqdm is not None:
            self._tqdm.write(message, file=self.stream)
        else:
            print(message, file=self.stream, flush=True)

    def close(self) -> None:
        if self._tqdm is not None:
            if not self._shared:
                self._tqdm.close()
            self._tqdm = None
        if self._own_phase is not None:
            own, self._own_phase = self._own_phase, None
            own.__exit__(None, None, None)

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def bar(total: int | None, unit: str, desc: str | None = None, file: IO[str] | None = None,
        enabled: bool | None = None) -> Bar:
    """A progress bar over ``total`` items of ``unit`` on ``file`` (default stderr): drawn
    on a terminal only; ``enabled`` as the ``progress`` arguments (module docstring)."""
    return Bar(total, unit, desc, file, enabled)
