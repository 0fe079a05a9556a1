"""Numba kernel of the CSV writer: exact (round-trip) float64 -> decimal text (private).

Grisu2 (Loitsch 2010, "Printing floating-point numbers quickly and accurately with integers";
the layout follows the public-domain/MIT implementation in nlohmann/json ``to_chars``): the
value's rounding interval is scaled by a cached power of ten into 64-bit fixed point and the
digits are generated with integer arithmetic only. The digits always lie strictly inside the
value's rounding interval (shrunk by one unit of the 64-bit product's error on each side), so
a correctly rounded parser gives back the same float64; the result is the shortest such
string for all but about 0.1 % of inputs (then longer than ``repr``, at most 17 digits).
The text is laid out like CPython ``repr``: fixed notation for decimal exponents -4 < n <= 16, else
``d.ddde±XX``; ``0.0`` and ``-0.0`` for zeros.
"""

from __future__ import annotations

from fractions import Fraction

import numba
import numpy as np


def _cached_powers() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """10^k for k = -300, -292, ..., 324 as normalised 64-bit significand f and exponent e."""
    ks = np.arange(-300, 325, 8, dtype=np.int64)
    fs = np.zeros(ks.size, dtype=np.uint64)
    es = np.zeros(ks.size, dtype=np.int64)
    for i, k in enumerate(ks):
        v = Fraction(10) ** int(k)
        e = v.numerator.bit_length() - v.denominator.bit_length() - 64
        while v / Fraction(2) ** e >= 2**64:
            e += 1
        while v / Fraction(2) ** e < 2**63:
            e -= 1
        f = round(v / Fraction(2) ** e)
        if f == 2**64:  # rounding carried out of 64 bits
            f //= 2
            e += 1
        fs[i] = f
        es[i] = e
    return fs, es, ks


CACHED_F, CACHED_E, CACHED_K = _cached_powers()

_M32 = np.uint64(0xFFFFFFFF)
_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U10 = np.uint64(10)
_U32 = np.uint64(32)
_HIDDEN = np.uint64(1 << 52)
_FRAC_MASK = np.uint64((1 << 52) - 1)


@numba.njit(cache=True, inline="always")
def _mul(xf, xe, yf, ye):
    """Upper 64 bits (rounded) of the 128-bit product, with its binary exponent."""
    u_lo = xf & _M32
    u_hi = xf >> _U32
    v_lo = yf & _M32
    v_hi = yf >> _U32
    p0 = u_lo * v_lo
    p1 = u_lo * v_hi
    p2 = u_hi * v_lo
    p3 = u_hi * v_hi
    q = (p0 >> _U32) + (p1 & _M32) + (p2 & _M32) + np.uint64(1 << 31)
    h = p3 + (p2 >> _U32) + (p1 >> _U32) + (q >> _U32)
    return h, xe + ye + 64


@numba.njit(cache=True, inline="always")
def _round_weed(buf, pos, dist, delta, rest, ten_k):
    while (
        rest < dist
        and delta - rest >= ten_k
        and (rest + ten_k < dist or dist - rest > rest + ten_k - dist)
    ):
        buf[pos - 1] -= 1
        rest += ten_k


@numba.njit(cache=True)
def _grisu2(bits, digits):
    """Digits of a positive finite float64 (bit pattern ``bits``) into ``digits``.

    Returns (number of digits, decimal exponent k): value ~ digits * 10^k.
    """
    biased = np.int64(bits >> np.uint64(52))
    frac = bits & _FRAC_MASK
    if biased == 0:
        vf = frac
        ve = np.int64(-1074)
    else:
        vf = frac + _HIDDEN
        ve = biased - 1075
    closer = frac == _U0 and biased > 1
    # boundaries m- and m+ (halfway to the neighbours)
    mpf = (vf << _U1) + _U1
    mpe = ve - 1
    if closer:
        mmf = (vf << np.uint64(2)) - _U1
        mme = ve - 2
    else:
        mmf = (vf << _U1) - _U1
        mme = ve - 1
    while (mpf >> np.uint64(63)) == _U0:  # normalise m+
        mpf <<= _U1
        mpe -= 1
    mmf <<= np.uint64(mme - mpe)
    mme = mpe
    while (vf >> np.uint64(63)) == _U0:  # normalise v
        vf <<= _U1
        ve -= 1
    # cached power c = 10^-k with the product's exponent in [alpha, gamma] = [-60, -32]
    f = -60 - mpe - 1
    k = (f * 78913) // (1 << 18)
    if f * 78913 - k * (1 << 18) > 0:
        k += 1  # ceil(f * log10(2))
    idx = (300 + k + 7) // 8
    cf = CACHED_F[idx]
    ce = CACHED_E[idx]
    dec_exp = -CACHED_K[idx]
    wf, we = _mul(vf, ve, cf, ce)
    wmf, _ = _mul(mmf, mme, cf, ce)
    wpf, wpe = _mul(mpf, mpe, cf, ce)
    wmf += _U1  # shrink the interval by the product's error
    wpf -= _U1
    delta = wpf - wmf
    dist = wpf - wf
    sh = np.uint64(-wpe)
    one_f = _U1 << sh
    p1 = wpf >> sh
    p2 = wpf & (one_f - _U1)
    # integral part: largest power of ten <= p1
    pow10 = _U1
    nd = 1
    while pow10 * _U10 <= p1:
        pow10 *= _U10
        nd += 1
    n = 0
    while nd > 0:
        d = p1 // pow10
        p1 = p1 - d * pow10
        digits[n] = np.int64(d) + 48
        n += 1
        nd -= 1
        rest = (p1 << sh) + p2
        if rest <= delta:
            dec_exp += nd
            _round_weed(digits, n, dist, delta, rest, pow10 << sh)
            return n, dec_exp
        pow10 //= _U10
    # fractional part
    m = 0
    while True:
        p2 *= _U10
        delta *= _U10
        dist *= _U10
        d = p2 >> sh
        p2 &= one_f - _U1
        digits[n] = np.int64(d) + 48
        n += 1
        m += 1
        if p2 <= delta:
            break
    dec_exp -= m
    _round_weed(digits, n, dist, delta, p2, one_f)
    return n, dec_exp


@numba.njit(cache=True, inline="always")
def _put_int(out, pos, v):
    """Decimal digits of a non-negative int, at least two (exponent style of repr)."""
    if v >= 100:
        out[pos] = 48 + v // 100
        pos += 1
        v %= 100
    out[pos] = 48 + v // 10
    out[pos + 1] = 48 + v % 10
    return pos + 2


@numba.njit(cache=True)
def _put_float(out, pos, x, bits, digits):
    """Append the round-trip text of finite ``x``; returns the new position."""
    if bits >> np.uint64(63):
        out[pos] = 45  # '-'
        pos += 1
    if x == 0.0:
        out[pos] = 48
        out[pos + 1] = 46
        out[pos + 2] = 48
        return pos + 3
    k, e = _grisu2(bits & np.uint64(0x7FFFFFFFFFFFFFFF), digits)
    n = k + e  # decimal point position: value = 0.d1d2... * 10^n
    if -4 < n <= 16:
        if n <= 0:  # 0.000ddd
            out[pos] = 48
            out[pos + 1] = 46
            pos += 2
            for _ in range(-n):
                out[pos] = 48
                pos += 1
            for i in range(k):
                out[pos] = digits[i]
                pos += 1
        elif n >= k:  # ddd000.0
            for i in range(k):
                out[pos] = digits[i]
                pos += 1
            for _ in range(n - k):
                out[pos] = 48
                pos += 1
            out[pos] = 46
            out[pos + 1] = 48
            pos += 2
        else:  # dd.ddd
            for i in range(n):
                out[pos] = digits[i]
                pos += 1
            out[pos] = 46
            pos += 1
            for i in range(n, k):
                out[pos] = digits[i]
                pos += 1
        return pos
    out[pos] = digits[0]
    pos += 1
    if k > 1:
        out[pos] = 46
        pos += 1
        for i in range(1, k):
            out[pos] = digits[i]
            pos += 1
    out[pos] = 101  # 'e'
    x10 = n - 1
    if x10 < 0:
        out[pos + 1] = 45
        x10 = -x10
    else:
        out[pos + 1] = 43
    return _put_int(out, pos + 2, x10)


#: upper bound of bytes per value including its separator ('-', 17 digits, '.', 'e-308', ',')
MAX_CHARS = 26


@numba.njit(cache=True, nogil=True)
def format_rows(matrix, bits, out):
    """CSV rows of an (n, m) float64 matrix (``bits``: its uint64 view) into ``out``.

    Returns the number of bytes written.
    """
    digits = np.zeros(24, dtype=np.uint8)
    pos = 0
    nr, nc = matrix.shape
    for i in range(nr):
        for j in range(nc):
            pos = _put_float(out, pos, matrix[i, j], bits[i, j], digits)
            out[pos] = 44 if j < nc - 1 else 10  # ',' or '\n'
            pos += 1
    return pos
