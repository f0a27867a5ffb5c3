"""A numba CSV number parser: selected columns of a numeric CSV body into a float64 array.

Numbers are parsed exactly (correctly rounded, like :func:`float`): a decimal mantissa of up
to 18 digits times a power of ten is computed in double-double arithmetic and rounded once;
the rare fields where that cannot be decided (more than 18 significant digits, extreme
exponents, a product too close to a rounding midpoint) are handed back to Python's
:func:`float`. ``nan`` and ``inf`` are accepted (the log validation rejects them with a
clear message). Unused columns are only tokenized, so they may hold text.
"""

from __future__ import annotations

from fractions import Fraction

import numba as nb
import numpy as np
from numpy.typing import NDArray

PARSE_OK = 0
PARSE_FIELDS = 1  # a line has another number of fields than the header
PARSE_NUMBER = 2  # a used field is not a number
PARSE_SLOW_OVERFLOW = 3  # too many fields for the exact fallback

_E_MIN, _E_MAX = -340, 308
_MAX_DIGITS = 18  # significant digits held exactly in an int64 mantissa


def _power_table() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    hi = np.zeros(_E_MAX - _E_MIN + 1)
    lo = np.zeros(_E_MAX - _E_MIN + 1)
    for k, e in enumerate(range(_E_MIN, _E_MAX + 1)):
        exact = Fraction(10) ** e
        hi[k] = float(exact)
        lo[k] = float(exact - Fraction(hi[k])) if hi[k] != 0.0 else 0.0
    return hi, lo


POW10_HI, POW10_LO = _power_table()
_EXACT_POW10 = np.array([10.0**k for k in range(23)])


@nb.njit(cache=True, nogil=True, inline="always")
def _split(a):
    c = 134217729.0 * a
    hi = c - (c - a)
    return hi, a - hi


@nb.njit(cache=True, nogil=True)
def _scale(m, e10, pow_hi, pow_lo, exact_pow):
    """Correctly rounded ``m * 10**e10`` for ``0 < m < 10**18``; NaN when undecidable."""
    if m == 0:
        return 0.0
    if m < 9007199254740992 and -22 <= e10 <= 22:
        # Clinger's fast path: both operands exact, one rounding.
        if e10 >= 0:
            return np.float64(m) * exact_pow[e10]
        return np.float64(m) / exact_pow[-e10]
    if e10 < -300 or e10 > 288:
        return np.nan
    mh = np.float64(m)
    ml = np.float64(m - np.int64(mh))  # exact: |m - mh| < 2**10
    ph = pow_hi[e10 - _E_MIN]
    pl = pow_lo[e10 - _E_MIN]
    p = mh * ph
    ah, al = _split(mh)
    bh, bl = _split(ph)
    perr = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    s = perr + (mh * pl + ml * ph)
    # m * 10**e10 lies within bnd of p + s (double-double error ~2**-101 |p|). Rounding is
    # monotonic: when p + s - bnd and p + s + bnd round to the same double, so does the exact
    # value, and that double is the correctly rounded result.
    bnd = abs(p) * 8.077935669463161e-28  # 2**-90
    lo = p + (s - bnd)
    hi = p + (s + bnd)
    if lo != hi or not np.isfinite(lo) or abs(lo) < 1e-290:
        return np.nan
    return lo


@nb.njit(cache=True, nogil=True)
def parse_number(buf, a, b, pow_hi, pow_lo, exact_pow):
    """Parse ``buf[a:b]``; returns ``(value, code)`` with code 0 ok, 1 slow, 2 not a number."""
    while a < b and (buf[a] == 32 or buf[a] == 9):
        a += 1
    while b > a and (buf[b - 1] == 32 or buf[b - 1] == 9):
        b -= 1
    if b - a >= 2 and buf[a] == 34 and buf[b - 1] == 34:
        a += 1
        b -= 1
    if a >= b:
        return 0.0, 2
    neg = False
    if buf[a] == 45 or buf[a] == 43:
        neg = buf[a] == 45
        a += 1
    if a < b and (buf[a] | 32) in (110, 105):  # n, i
        word = 0
        size = b - a
        if (
            size == 3
            and (buf[a] | 32) == 110
            and (buf[a + 1] | 32) == 97
            and (buf[a + 2] | 32) == 110
        ):
            return np.nan, 0
        if (
            (size == 3 or size == 8)
            and (buf[a] | 32) == 105
            and (buf[a + 1] | 32) == 110
            and (buf[a + 2] | 32) == 102
        ):
            word = 1
        if word == 1:
            return (-np.inf if neg else np.inf), 0
        return 0.0, 2
    # Fast path: at most 18 digits in all (leading zeros included), optional exponent.
    p = a
    m = np.int64(0)
    while p < b and 48 <= buf[p] <= 57:
        m = m * 10 + (np.int64(buf[p]) - 48)
        p += 1
    n_int = p - a
    n_frac = 0
    if p < b and buf[p] == 46:
        p += 1
        q = p
        while p < b and 48 <= buf[p] <= 57:
            m = m * 10 + (np.int64(buf[p]) - 48)
            p += 1
        n_frac = p - q
    if n_int + n_frac <= _MAX_DIGITS and n_int + n_frac > 0:
        e10 = -n_frac
        ok = True
        if p < b and (buf[p] | 32) == 101:
            p += 1
            eneg = False
            if p < b and (buf[p] == 45 or buf[p] == 43):
                eneg = buf[p] == 45
                p += 1
            if p >= b:
                ok = False
            ev = 0
            while p < b and 48 <= buf[p] <= 57:
                if ev < 100000:
                    ev = ev * 10 + (np.int64(buf[p]) - 48)
                p += 1
            e10 += -ev if eneg else ev
        if ok and p == b:
            if m == 0:
                return (-0.0 if neg else 0.0), 0
            value = _scale(m, e10, pow_hi, pow_lo, exact_pow)
            if np.isnan(value):
                return 0.0, 1
            return (-value if neg else value), 0
        if not ok:
            return 0.0, 2
    # General path: long mantissas (digits past the 18th only shift the exponent).
    m = np.int64(0)
    digits = 0
    e10 = 0
    truncated = False
    seen = False
    while a < b and 48 <= buf[a] <= 57:
        seen = True
        d = np.int64(buf[a]) - 48
        if digits < _MAX_DIGITS:
            if m > 0 or d > 0:
                m = m * 10 + d
                digits += 1
        else:
            e10 += 1
            if d != 0:
                truncated = True
        a += 1
    if a < b and buf[a] == 46:
        a += 1
        while a < b and 48 <= buf[a] <= 57:
            seen = True
            d = np.int64(buf[a]) - 48
            if digits < _MAX_DIGITS:
                if m > 0 or d > 0:
                    m = m * 10 + d
                    digits += 1
                e10 -= 1
            elif d != 0:
                truncated = True
            a += 1
    if not seen:
        return 0.0, 2
    if a < b and (buf[a] | 32) == 101:
        a += 1
        eneg = False
        if a < b and (buf[a] == 45 or buf[a] == 43):
            eneg = buf[a] == 45
            a += 1
        if a >= b:
            return 0.0, 2
        ev = 0
        while a < b and 48 <= buf[a] <= 57:
            if ev < 100000:
                ev = ev * 10 + (buf[a] - 48)
            a += 1
        e10 += -ev if eneg else ev
    if a != b:
        return 0.0, 2
    if truncated:
        return 0.0, 1
    if m == 0:
        return (-0.0 if neg else 0.0), 0
    value = _scale(m, e10, pow_hi, pow_lo, exact_pow)
    if np.isnan(value):
        return 0.0, 1
    return (-value if neg else value), 0


@nb.njit(cache=True, nogil=True)
def _quick_number(buf, p, n, pow_hi, pow_lo, exact_pow):
    """One pass over a plain number at ``buf[p:]`` (blanks, sign, <= 18 digits, exponent).

    Returns ``(value, end)``; ``end`` is -1 when the field needs the careful path (quotes,
    nan/inf, long mantissas, undecidable rounding, or no number at all).
    """
    while p < n and (buf[p] == 32 or buf[p] == 9):
        p += 1
    neg = False
    if p < n and (buf[p] == 45 or buf[p] == 43):
        neg = buf[p] == 45
        p += 1
    m = np.int64(0)
    q = p
    while p < n and 48 <= buf[p] <= 57:
        m = m * 10 + (np.int64(buf[p]) - 48)
        p += 1
    count = p - q
    e10 = 0
    if p < n and buf[p] == 46:
        p += 1
        q = p
        while p < n and 48 <= buf[p] <= 57:
            m = m * 10 + (np.int64(buf[p]) - 48)
            p += 1
        e10 = q - p
        count += p - q
    if count == 0 or count > _MAX_DIGITS:
        return 0.0, -1
    if p < n and (buf[p] | 32) == 101:
        p += 1
        eneg = False
        if p < n and (buf[p] == 45 or buf[p] == 43):
            eneg = buf[p] == 45
            p += 1
        q = p
        ev = 0
        while p < n and 48 <= buf[p] <= 57 and p - q < 6:
            ev = ev * 10 + (np.int64(buf[p]) - 48)
            p += 1
        if p == q or (p < n and 48 <= buf[p] <= 57):
            return 0.0, -1
        e10 += -ev if eneg else ev
    if m == 0:
        return (-0.0 if neg else 0.0), p
    value = _scale(m, e10, pow_hi, pow_lo, exact_pow)
    if np.isnan(value):
        return 0.0, -1
    return (-value if neg else value), p


@nb.njit(cache=True, nogil=True)
def parse_body(buf, pos, n_cols, use, out, slow, pow_hi, pow_lo, exact_pow):
    """Parse CSV lines from ``buf[pos:]`` into ``out``.

    Parameters
    ----------
    buf : ndarray of uint8
    pos : int
        Offset of the first data line.
    n_cols : int
        Fields per line (from the header).
    use : ndarray of int64, shape (n_cols,)
        Output column of each field, -1 for a field that is skipped.
    out : ndarray of float64, shape (R, U)
        Output; ``R`` at least the number of data lines.
    slow : ndarray of int64, shape (S, 4)
        Output: ``(row, column, start, stop)`` of the fields left to Python's ``float``.

    Returns
    -------
    rows : int
        Data lines parsed.
    n_slow : int
    code : int
        ``PARSE_OK`` or the error; then ``rows`` is the 0-based data line of the error and
        ``n_slow`` the field index.
    """
    n = buf.shape[0]
    row = 0
    n_slow = 0
    while pos < n:
        # skip blank lines
        q = pos
        while q < n and (buf[q] == 32 or buf[q] == 9 or buf[q] == 13):
            q += 1
        if q < n and buf[q] == 10:
            pos = q + 1
            continue
        if q >= n:
            break
        col = 0
        while True:
            start = pos
            k = use[col] if col < n_cols else -1
            if k >= 0:
                value, end = _quick_number(buf, pos, n, pow_hi, pow_lo, exact_pow)
                if end >= 0:
                    while end < n and (buf[end] == 32 or buf[end] == 9 or buf[end] == 13):
                        end += 1
                    if end >= n or buf[end] == 44 or buf[end] == 10:
                        out[row, k] = value
                        pos = end
                        col += 1
                        if pos >= n or buf[pos] == 10:
                            pos += 1
                            break
                        pos += 1  # the comma
                        continue
            quoted = False
            while pos < n:
                c = buf[pos]
                if c == 34:
                    quoted = not quoted
                elif not quoted and (c == 44 or c == 10):
                    break
                pos += 1
            stop = pos
            if stop > start and buf[stop - 1] == 13 and (pos >= n or buf[pos] == 10):
                stop -= 1
            if col >= n_cols:
                return row, col, PARSE_FIELDS
            k = use[col]
            if k >= 0:
                value, code = parse_number(buf, start, stop, pow_hi, pow_lo, exact_pow)
                if code == 2:
                    return row, col, PARSE_NUMBER
                if code == 1:
                    if n_slow >= slow.shape[0]:
                        return row, col, PARSE_SLOW_OVERFLOW
                    slow[n_slow, 0] = row
                    slow[n_slow, 1] = k
                    slow[n_slow, 2] = start
                    slow[n_slow, 3] = stop
                    n_slow += 1
                out[row, k] = value
            col += 1
            if pos >= n or buf[pos] == 10:
                pos += 1
                break
            pos += 1  # the comma
        if col != n_cols:
            return row, col, PARSE_FIELDS
        row += 1
    return row, n_slow, PARSE_OK
