"""A small progress line for long runs (only on a terminal)."""
import sys
import time


class Progress:
    def __init__(self, t_start, t_end, label="run", enabled=True, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t_start, self.t_end, self.label = t_start, t_end, label
        self.wall0 = time.perf_counter()
        self._last = 0.0

    def update(self, t, extra=""):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.25 and t < self.t_end:
            return
        self._last = now
        span = max(self.t_end - self.t_start, 1e-300)
        frac = min(max((t - self.t_start) / span, 0.0), 1.0)
        el = now - self.wall0
        eta = el * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}%  t = {t:9.1f} / {self.t_end:.1f} s"
                          f"  wall {el:6.1f} s  eta {eta:6.1f} s {extra}   ")
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
