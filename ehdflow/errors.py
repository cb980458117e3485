"""Error types that the CLI turns into one clear message (no traceback)."""

from __future__ import annotations


class EhdflowError(Exception):
    """Base class of every user-facing ehdflow error."""


class CaseError(EhdflowError, ValueError):
    """A case-file or ``--set`` value is invalid.

    Carries the dotted key, the offending value and the allowed range so the
    message always says what to change.
    """

    def __init__(self, key: str, value, allowed: str, hint: str = ""):
        self.key, self.value, self.allowed = key, value, allowed
        msg = f"{_printable(key)} = {value_text(value)} is invalid: allowed {allowed}"
        if hint:
            msg += f" ({_printable(hint)})"
        super().__init__(msg)


def plain_value(value):
    """``value`` with NumPy scalars and arrays (also inside lists, tuples and dicts) as plain Python numbers and
    lists, so that a message shows ``3.0``, not ``np.float64(3.0)`` (NumPy itself is not imported)."""
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, list):
        return [plain_value(v) for v in value]
    if type(value) is tuple:
        return tuple(plain_value(v) for v in value)
    if isinstance(value, dict):
        return {k: plain_value(v) for k, v in value.items()}
    return value


def value_text(value) -> str:
    """The one way a value is written into an error message: ``repr`` of its plain form (``plain_value``):
    ``3.0``, ``'ohmic'``, ``[1.0, 2.0]``."""
    return repr(plain_value(value))


def _printable(text) -> str:
    """``text`` with control characters escaped, so the message stays one line (keys come from user input)."""
    text = str(text)
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ConvergenceError(EhdflowError, RuntimeError):
    """An iterative solver did not reach its tolerance.

    ``history`` is the residual history, ``state`` the last iterate (or any
    object describing the state reached), so nothing is silently returned;
    ``hint`` says what to try.
    """

    def __init__(self, solver: str, history, tol: float, state=None, hint: str | None = None):
        self.solver, self.history, self.tol, self.state = solver, list(history), tol, state
        self.hint = hint
        last = self.history[-1] if self.history else float("nan")
        super().__init__(
            f"{solver} did not converge: residual {last:.3e} after "
            f"{len(self.history)} iterations (tolerance {tol:.1e}); "
            f"residual history (first/last 5): {self._summary()}" + (f"; try: {hint}" if hint else "")
        )

    def add_context(self, text: str) -> "ConvergenceError":
        """Put ``text`` (where the solve was: a voltage, a state) in front of the message; returns ``self``, so
        that ``raise exc.add_context(...)`` keeps the traceback. Contexts added on the way out read outermost
        first: ``pump curve 'x' at 3 kV: blocked state (Q = 0): coupled Newton … did not converge …``."""
        self.context = [text, *getattr(self, "context", [])]
        self.args = (f"{text}: {self.args[0]}" if self.args else text,)
        return self

    def _summary(self) -> str:
        h = self.history
        pick = h if len(h) <= 10 else h[:5] + h[-5:]
        return ", ".join(f"{r:.2e}" for r in pick)


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the command line and of sweep workers: one line ``WARNING: <message>`` on
    stderr, without the file, line number, category and source line of Python's default format (installed by
    ``ehdflow.cli.main.main`` and ``ehdflow.sweep.execute``)."""
    import sys

    stream = sys.stderr if file is None else file
    try:
        stream.write(f"WARNING: {message}\n")
        stream.flush()
    except (OSError, ValueError):  # a closed or broken stderr: the warning is lost, the run goes on
        pass
