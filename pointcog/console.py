"""What the long jobs show on the terminal: tqdm progress bars and the command line's log lines, both on stderr.

Library code logs with :mod:`logging` (``logging.getLogger(__name__)``) and draws its long loops with
:func:`progress_bar`; the command line calls :func:`configure_logging` once. A bar shows only when stderr is
a terminal (tqdm's ``disable=None``) and its caller passes ``enabled=True`` (the command line passes false
for ``--quiet`` and ``--json``), so piped or redirected output holds no bar lines and stdout never does;
``TQDM_DISABLE=1`` in the environment turns every bar off. Log lines are written through ``tqdm.write`` so
that a bar being drawn is cleared first and redrawn under them. tqdm is imported with the first bar (its
import reads package metadata, which a command's start-up should not pay for).
"""

from __future__ import annotations

import functools
import io
import logging
import sys
from collections.abc import Iterable
from typing import Any

#: the packages whose loggers :func:`configure_logging` sets up
PACKAGES = ("pointcog", "sim")


@functools.cache
def _bar_class() -> Any:
    """tqdm without its monitor thread (it only re-times stalled bars; a thread would also be running when the
    dataset forks its workers)."""
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0

    return Bar


def progress_bar(
    iterable: Iterable[Any] | None = None,
    *,
    total: int | None = None,
    desc: str | None = None,
    unit: str = "it",
    enabled: bool = True,
    leave: bool = True,
    **options: Any,
) -> Any:
    """A tqdm bar on stderr over ``iterable`` (or updated by hand with ``.update(n)``), shown only on a terminal
    and when ``enabled``; ``options`` go to tqdm (``bar_format``, ``postfix``, ...). Use it as a context manager
    or close it, so the line is finished."""
    return _bar_class()(
        iterable,
        total=total,
        desc=desc,
        unit=unit,
        disable=None if enabled else True,
        file=sys.stderr,
        leave=leave,
        **_size(sys.stderr),
        **options,
    )


def _size(stream: Any) -> dict[str, Any]:
    """tqdm's size options: follow the terminal's size, or 80 x 24 where it reports none (a pseudo-terminal opened
    without a size reports 0 x 0, which tqdm takes as no room: it would draw nothing)."""
    import os

    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, ValueError, OSError, io.UnsupportedOperation):
        size = os.terminal_size((0, 0))
    return {"dynamic_ncols": True} if size.columns >= 20 and size.lines >= 2 else {"ncols": 80, "nrows": 24}


class _Formatter(logging.Formatter):
    """``message`` for INFO and below, ``LEVEL: message`` for warnings and errors; with ``detailed``, every line
    names its level and logger."""

    def __init__(self, detailed: bool) -> None:
        super().__init__("%(levelname)s %(name)s: %(message)s" if detailed else "%(message)s")
        self.detailed = detailed

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        return text if self.detailed or record.levelno < logging.WARNING else f"{record.levelname}: {text}"


class ConsoleHandler(logging.Handler):
    """Writes each record to the current ``sys.stderr``, through ``tqdm.write`` once a bar has been made (a bar
    in progress is redrawn below the line); the stream is looked up per record, so a replaced stderr (a test's
    capture) is followed."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            line = self.format(record)
            if _bar_class.cache_info().currsize:
                _bar_class().write(line, file=sys.stderr)
            else:
                sys.stderr.write(line + "\n")
                sys.stderr.flush()
        except Exception:  # logging's contract: a failing handler reports and goes on
            self.handleError(record)


def configure_logging(debug: bool = False, quiet: bool = False) -> None:
    """Send the ``pointcog`` and ``sim`` loggers' records to stderr: INFO and above in plain lines, DEBUG too
    (with level and logger names) with ``debug``, warnings only with ``quiet``. Called again, it replaces the
    handler it added before (no line is written twice)."""
    level = logging.DEBUG if debug else logging.WARNING if quiet else logging.INFO
    for name in PACKAGES:
        logger = logging.getLogger(name)
        for old in [h for h in logger.handlers if isinstance(h, ConsoleHandler)]:
            logger.removeHandler(old)
        handler = ConsoleHandler(level)
        handler.setFormatter(_Formatter(detailed=debug))
        logger.addHandler(handler)
        logger.setLevel(level)
