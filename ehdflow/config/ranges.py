"""The one rule for a range FIRST:LAST:STEP: first, first + step, … and LAST itself, never beyond it.

``1:11:3`` gives 1, 4, 7, 10, 11 — the last value is always included, as
every help text says, whether or not the step lands on it.
"""

from __future__ import annotations

import math
import re

from ehdflow.errors import CaseError


def inclusive_range(first: float, last: float, step: float, key: str = "range", max_count: int = 10000,
                    digits: int = 10) -> tuple[float, ...]:
    """``first, first + step, …`` up to ``last``, with ``last`` appended when the step misses it.

    Values are rounded to ``digits`` decimals (so 0.1 steps print as typed). CaseError naming ``key`` when
    a bound is not finite, ``step <= 0``, ``last < first`` or more than ``max_count`` values would result
    (checked before anything is built, so 1:1e9:1e-9 cannot hang).
    """
    allowed = f"FIRST:LAST:STEP with finite numbers, STEP > 0, LAST >= FIRST, at most {max_count} values"
    if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in (first, last, step)) or step <= 0 \
            or last < first:
        raise CaseError(key, f"{first}:{last}:{step}", allowed)
    span = (last - first) / step
    if span + 1 > max_count:
        raise CaseError(key, f"{first}:{last}:{step}", allowed, f"{math.floor(span) + 1} values")
    n = int(math.floor(span + 1e-9)) + 1
    values = [round(first + i * step, digits) for i in range(n)]
    if values[-1] < last - 1e-9 * step:
        values.append(round(last, digits))
    return tuple(values)


#: the one grammar of a list of numbers on the command line (``--voltages-kV``, ``--gaps-mm``, …)
VALUES_FORM = ("space-separated numbers, comma lists or FIRST:LAST:STEP ranges (LAST included), mixed freely, "
               "e.g. 1 2, 6,8,10, 1:11:1 or 1:5:1,8 10")


def value_list(key: str, words, unit: str = "", positive: bool = True, max_count: int = 10000) -> tuple[float, ...]:
    """The numbers of ``words`` (a string or a sequence of strings) in the one list grammar ``VALUES_FORM``.

    Each word is split at commas and white space; each item is a number or FIRST:LAST:STEP (``inclusive_range``, LAST
    included); empty items are skipped and the order is kept. Every value must be finite (and > 0 with
    ``positive``), at least one and at most ``max_count`` in all; otherwise a CaseError naming ``key``, the
    offending value and the allowed form.
    """
    words = [words] if isinstance(words, str) else list(words)
    what = "numbers" + (f" in {unit}" if unit else "") + (" > 0" if positive else "")
    allowed = f"{what}: {VALUES_FORM}"
    values: list[float] = []
    for word in words:
        for item in re.split(r"[,\s]+", str(word)):
            item = item.strip()
            if not item:
                continue
            try:
                if ":" in item:
                    first, last, step = (float(x) for x in item.split(":"))
                    part = inclusive_range(first, last, step, key, max_count)
                else:
                    part = (float(item),)
            except ValueError as exc:
                if isinstance(exc, CaseError):
                    raise
                raise CaseError(key, item, allowed) from None
            bad = [v for v in part if not math.isfinite(v) or (positive and not v > 0)]
            if bad:
                raise CaseError(key, item, allowed)
            values += part
            if len(values) > max_count:
                raise CaseError(key, " ".join(map(str, words)), allowed, f"more than {max_count} values")
    if not values:
        raise CaseError(key, " ".join(map(str, words)), allowed)
    return tuple(values)
