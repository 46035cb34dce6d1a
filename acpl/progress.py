"""Progress bars that suit where the output goes.

On a terminal: tqdm's bar, redrawn in place. Into a file or a pipe (a background run's
log): one plain line at most every ``LOG_INTERVAL`` seconds and one at the end, so a
log of a long study stays readable instead of filling with redraws.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

#: Seconds between two progress lines when the output is not a terminal.
LOG_INTERVAL = 60.0


class _LogLines(tqdm):
    """tqdm that writes whole lines (ending in a newline) instead of redrawing one."""

    _last_line = float("-inf")

    def display(self, msg=None, pos=None):
        self.fp.write(self.__str__() + "\n" if msg is None else msg + "\n")
        self.fp.flush()
        return True

    def refresh(self, nolock=False, lock_args=None):
        """set_postfix refreshes on every call: keep to one line per interval, and the last."""
        if self.disable:
            return
        now = self._time()
        if now - self._last_line < LOG_INTERVAL and (self.total is None or self.n < self.total):
            return
        self._last_line = now
        super().refresh(nolock=nolock, lock_args=lock_args)


def progress_bar(iterable=None, desc: str = "", total: int | None = None, enabled: bool = True, **kw) -> tqdm:
    """A progress bar over ``iterable`` (tqdm's keywords pass through); off when not ``enabled``."""
    stream = kw.pop("file", sys.stderr)
    if stream.isatty() if hasattr(stream, "isatty") else False:
        return tqdm(iterable, desc=desc, total=total, disable=not enabled, file=stream, **kw)
    return _LogLines(iterable, desc=desc, total=total, disable=not enabled, file=stream, mininterval=LOG_INTERVAL,
                     maxinterval=LOG_INTERVAL, ascii=True, **kw)
