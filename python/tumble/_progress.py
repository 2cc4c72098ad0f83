"""The progress display of a run: a tqdm bar (tqdm.auto: a widget in Jupyter, a bar in a
terminal) when tqdm is installed, else a plain line."""

import sys
import time

# Seconds between plain lines when standard error is not a terminal.
PLAIN_EVERY = 10.0


def _status(strain, s2, pressure):
    parts = [f"strain {strain:.4g}"]
    if s2 is not None:
        parts.append(f"S2 {s2:.3f}")
    if pressure is not None:
        parts.append(f"p {pressure:.3e}")
    return "  ".join(parts)


class _Tqdm:
    def __init__(self, tqdm, total, desc):
        self.bar = tqdm(total=total, desc=desc, unit="step", unit_scale=True)

    def __call__(self, step, steps, strain, s2, pressure):
        if self.bar.total != steps:
            self.bar.total = steps
        self.bar.update(step - self.bar.n)
        self.bar.set_postfix_str(_status(strain, s2, pressure), refresh=True)

    def close(self, step=None):
        if step is not None:
            self.bar.update(step - self.bar.n)
        self.bar.close()


class _Plain:
    def __init__(self, total, desc):
        self.total, self.desc = total, desc
        self.started = time.monotonic()
        self.last = 0.0
        self.step = 0
        self.width = 0
        self.terminal = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()

    def _line(self, step, tail):
        pct = 100.0 * step / max(self.total, 1)
        return f"{self.desc}: step {step}/{self.total} ({pct:.0f}%)  {tail}"

    def __call__(self, step, steps, strain, s2, pressure):
        self.total, self.step = steps, step
        now = time.monotonic()
        if self.terminal:
            self._rewrite(self._line(step, _status(strain, s2, pressure)))
            sys.stderr.flush()
        elif now - self.last >= PLAIN_EVERY:
            self.last = now
            print(self._line(step, _status(strain, s2, pressure)), file=sys.stderr, flush=True)

    def _rewrite(self, line):
        # Over the previous line, padded to cover it.
        sys.stderr.write("\r" + line.ljust(self.width))
        self.width = len(line)

    def close(self, step=None):
        step = self.step if step is None else step
        line = self._line(step, f"{time.monotonic() - self.started:.1f} s")
        if self.terminal:
            self._rewrite(line)
            sys.stderr.write("\n")
        else:
            print(line, file=sys.stderr)
        sys.stderr.flush()


def display(total, desc):
    """A progress display for ``total`` steps: called with (step, steps, strain, S2,
    pressure), closed with the last step reached."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _Plain(total, desc)
    return _Tqdm(tqdm, total, desc)
