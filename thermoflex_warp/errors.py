"""The two errors a user meets: a refused case key (:class:`CaseError`, exit status 2) and a
step that did not converge (:class:`ConvergenceError`, exit status 3)."""


class _Unset:
    """Marks "no value" in a :class:`CaseError` (picklable as the module singleton)."""

    def __repr__(self):
        return "<unset>"

    def __reduce__(self):
        return "_UNSET"


_UNSET = _Unset()


def _show(value, limit=200):
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class CaseError(ValueError):
    """A case key with a value the product refuses (exit status 2 on the command line).

    Attributes: ``key`` (dotted path, e.g. ``"plate.0.thickness"``), ``value`` (the value
    given; None where there was none, e.g. a missing key), ``allowed`` (the allowed
    values or range, with the unit), ``reason`` (what is wrong, short).
    ``str(e)`` reads ``"plate.0.thickness = -0.001: out of range, allowed: > 0 [m]"``.
    """

    def __init__(self, key, value=_UNSET, reason="invalid value", allowed="", detail=None,
                 show_value=True):
        super().__init__(key, value, reason, allowed, detail, show_value)
        self.key = str(key)
        self.value = None if value is _UNSET else value
        self.reason = reason
        self.allowed = allowed
        if detail is None:
            detail = reason + (f", allowed: {allowed}" if allowed else "")
        head = self.key if (value is _UNSET or not show_value) else f"{self.key} = {_show(value)}"
        self.message = f"{head}: {detail}"

    def __str__(self):
        return self.message


class ConvergenceError(RuntimeError):
    """Newton iterations did not converge; names the time, step and residual."""

    def __init__(self, message, t=None, step=None, quantity=None):
        super().__init__(message)
        self.t, self.step, self.quantity = t, step, quantity
