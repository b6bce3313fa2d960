/* Formats blocks of float64 rows as CSV text that parses back to the same bits.
 *
 * The digits come from Grisu2: F. Loitsch, "Printing Floating-Point Numbers
 * Quickly and Accurately with Integers", PLDI 2010, sections 5 and 6. The
 * value v and the two boundaries m- and m+ of the interval of reals that round
 * to v are scaled by a cached power of ten c_k (format_powers.h, generated with
 * exact integers by gen_powers.py) in 64-bit integer arithmetic. Each scaled
 * quantity is within one unit of its exact value, so the interval is narrowed
 * by one unit at each end; the digits generated are those of a number in the
 * narrowed interval, hence strictly inside (m-, m+): parsing them with any
 * correctly rounding reader (Python's float(), numpy, strtod) gives back v,
 * whatever the reader does with ties. Grisu2 is not always the shortest
 * (Loitsch measures about 99.9 % shortest); it always round-trips. The last
 * digit is then moved toward v while the number stays in the narrowed
 * interval and gets closer to v (as Grisu3's round_weed does, without its
 * check for an unsafe result), so the printed number is also close to v.
 *
 * Text: "nan", "inf", "-inf"; zero as "0" or "-0"; otherwise fixed notation
 * for 1e-4 <= |v| < 1e16 ("0.001", "12.5", "3") and scientific notation
 * outside ("1.5e-07", "2e+16" are written "1.5e-7", "2e16").
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "format_powers.h"

/* Bytes one value can take with its separator, at most. Grisu2 gives at most
 * 17 digits (the loop stops once a digit's unit is below Wp - Wm, and
 * Wp / (Wp - Wm) < 9.1e15), so the longest texts are "-d.dddddddddddddddde-ddd,"
 * (25) and "-0.000ddddddddddddddddd," (24). */
#define LVCA_FORMAT_MAX_BYTES 25
/* Bytes that must remain before a value is written: format_double's fixed-size
 * copies write up to 1 + 15 + 1 + 24 = 41 bytes past a value's start. */
#define LVCA_FORMAT_RESERVE 48

size_t lvca_format_max_bytes(void) { return LVCA_FORMAT_MAX_BYTES; }

/* The capacity lvca_format_rows needs for n_values. */
size_t lvca_format_capacity(size_t n_values)
{
    return n_values * LVCA_FORMAT_MAX_BYTES + LVCA_FORMAT_RESERVE;
}

/* The upper 64 bits of a * b, rounded to nearest (half up), with 32-bit
 * halves so that it needs no 128-bit type. The error against a * b / 2^64
 * is at most half a unit. */
static inline uint64_t mul_hi_rounded(uint64_t a, uint64_t b)
{
    const uint64_t m32 = 0xffffffffu;
    uint64_t a_hi = a >> 32, a_lo = a & m32, b_hi = b >> 32, b_lo = b & m32;
    uint64_t hh = a_hi * b_hi, hl = a_hi * b_lo, lh = a_lo * b_hi, ll = a_lo * b_lo;
    /* bits 32..95 of the product, then bit 63 of the low half decides the rounding */
    uint64_t mid = (ll >> 32) + (hl & m32) + (lh & m32) + (1u << 31);
    return hh + (hl >> 32) + (lh >> 32) + (mid >> 32);
}

static int leading_zeros64(uint64_t x)
{
#if defined(__GNUC__) || defined(__clang__)
    return __builtin_clzll(x);
#else
    int n = 0;
    while (!(x & ((uint64_t)1 << 63))) { x <<= 1; n++; }
    return n;
#endif
}

static const uint64_t pow10_64[20] = {
    1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u, 10000000u, 100000000u, 1000000000u,
    10000000000u, 100000000000u, 1000000000000u, 10000000000000u, 100000000000000u,
    1000000000000000u, 10000000000000000u, 100000000000000000u, 1000000000000000000u,
    10000000000000000000u};

/* Moves the last digit down (toward v) while the number stays in the narrowed
 * interval and gets closer to v. rest = Wp - digits, unit = one step of the
 * last digit, to_v = Wp - W, delta = Wp - Wm, all in the same scaled units. */
static void round_toward_v(char *digits, int n, uint64_t delta, uint64_t rest, uint64_t unit,
                           uint64_t to_v)
{
    while (rest < to_v && delta - rest >= unit
           && (rest + unit < to_v || to_v - rest > rest + unit - to_v)) {
        digits[n - 1]--;
        rest += unit;
    }
}

/* Emits the digit p1 / unit of the integral part (unit = 100, 10 or 1, a
 * constant once inlined) and keeps the remainder in p1; true when the digits
 * so far are in the interval (then rounded toward v): rest <= delta. */
static inline int integral_digit(uint32_t *p1, uint32_t unit, char *digits, int *n, uint64_t p2, int shift,
                                 uint64_t delta, uint64_t to_v)
{
    uint32_t d = *p1 / unit;
    *p1 -= d * unit;
    digits[(*n)++] = (char)('0' + d);
    uint64_t rest = ((uint64_t)*p1 << shift) + p2;
    if (rest > delta) return 0;
    round_toward_v(digits, *n, delta, rest, (uint64_t)unit << shift, to_v);
    return 1;
}

/* Grisu2 on a finite, nonzero |v| with significand f (hidden bit included)
 * and binary exponent e (v = f * 2^e). Writes the decimal digits (no leading
 * zero, at most 17) and returns their count; *exp10 is the power of ten of
 * the last digit: v ~ digits * 10^exp10. */
static int grisu2(uint64_t f, int e, int lower_closer, char *digits, int *exp10)
{
    /* v, m+ and m- on 64 bits, with the binary exponent e_w of W (see gen_powers.py) */
    int lz = leading_zeros64(f);
    uint64_t w = f << lz;
    uint64_t wp = ((f << 1) + 1) << (lz - 1);
    uint64_t wm = lower_closer ? ((f << 2) - 1) << (lz - 2) : ((f << 1) - 1) << (lz - 1);
    int e_w = e - lz;

    /* k = ceil((alpha - 1 - e_w) * log10(2)): the product's exponent is in [alpha, alpha + 3] */
    int x = LVCA_ALPHA - 1 - e_w;
    int k = ((x * LVCA_LOG10_2_NUM + (LVCA_SHIFT_BIAS << LVCA_LOG10_2_SHIFT)) >> LVCA_LOG10_2_SHIFT)
            - LVCA_SHIFT_BIAS + (x != 0);
    uint64_t c = lvca_pow10_f[k - LVCA_POW10_K_MIN];
    int shift = -(e_w + lvca_pow10_e[k - LVCA_POW10_K_MIN] + 64); /* in [57, 60] */

    /* scaled by 10^k, each within one unit; narrow the interval by one unit each side */
    uint64_t W = mul_hi_rounded(w, c);
    uint64_t Wp = mul_hi_rounded(wp, c) - 1;
    uint64_t Wm = mul_hi_rounded(wm, c) + 1;
    uint64_t delta = Wp - Wm, to_v = Wp - W;

    /* Wp = p1 * 2^shift + p2, 4 <= p1 < 2^7: the digits of the integral part first */
    const uint64_t one = (uint64_t)1 << shift;
    uint32_t p1 = (uint32_t)(Wp >> shift);
    uint64_t p2 = Wp & (one - 1);
    int n = 0;
    if (p1 >= 100 && integral_digit(&p1, 100, digits, &n, p2, shift, delta, to_v)) {
        *exp10 = 2 - k;
        return n;
    }
    if ((n || p1 >= 10) && integral_digit(&p1, 10, digits, &n, p2, shift, delta, to_v)) {
        *exp10 = 1 - k;
        return n;
    }
    if (integral_digit(&p1, 1, digits, &n, p2, shift, delta, to_v)) {
        *exp10 = -k;
        return n;
    }
    int kappa = 0;
    /* then the fraction, one digit per multiplication by ten; p2 >= delta here, and
     * p2 < 2^60, so neither product overflows; to_v < delta is scaled at the end */
    for (;;) {
        p2 *= 10;
        delta *= 10;
        uint32_t d = (uint32_t)(p2 >> shift);
        if (d || n) digits[n++] = (char)('0' + d);
        p2 &= one - 1;
        kappa--;
        if (p2 <= delta) {
            *exp10 = kappa - k;
            round_toward_v(digits, n, delta, p2, one, to_v * pow10_64[-kappa]);
            return n;
        }
    }
}

/* Writes one double; returns the end of the text. */
static char *format_double(double v, char *out)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    uint64_t mantissa = bits & (((uint64_t)1 << 52) - 1);
    int biased = (int)((bits >> 52) & 0x7ff);

    if (biased == 0x7ff) {
        if (mantissa) { memcpy(out, "nan", 3); return out + 3; }
        if (bits >> 63) *out++ = '-';
        memcpy(out, "inf", 3);
        return out + 3;
    }
    if (bits >> 63) *out++ = '-';
    if (biased == 0 && mantissa == 0) { *out++ = '0'; return out; }

    uint64_t f = biased ? mantissa | ((uint64_t)1 << 52) : mantissa;
    int e = biased ? biased - 1075 : -1074;
    char digits[48]; /* 17 digits at most; copied 24 bytes at a time */
    int exp10;
    int n = grisu2(f, e, biased > 1 && mantissa == 0, digits, &exp10);

    /* The copies below are of a fixed 24 bytes, past the digits and the text's end
     * (into the slack that lvca_format_rows keeps), so they compile to a few moves. */
    int point = n + exp10; /* v = 0.d1d2...dn * 10^point */
    if (point > 0 && point <= 16) {
        memcpy(out, digits, 24);
        if (n <= point) { /* an integer: digits, then zeros */
            memset(out + n, '0', 16);
            return out + point;
        }
        out[point] = '.';
        memcpy(out + point + 1, digits + point, 24);
        return out + n + 1;
    }
    if (point > -4 && point <= 0) { /* 0.000ddd down to 1e-4 */
        memcpy(out, "0.000", 5);
        memcpy(out + 2 - point, digits, 24);
        return out + 2 - point + n;
    }
    /* d.ddde[-]x */
    out[0] = digits[0];
    out[1] = '.';
    memcpy(out + 2, digits + 1, 24);
    out += n > 1 ? n + 1 : 1;
    *out++ = 'e';
    int x = point - 1;
    if (x < 0) { *out++ = '-'; x = -x; }
    if (x >= 100) { *out++ = (char)('0' + x / 100); x %= 100; *out++ = (char)('0' + x / 10); }
    else if (x >= 10) *out++ = (char)('0' + x / 10);
    *out++ = (char)('0' + x % 10);
    return out;
}

/* Formats rows x cols doubles (C order) as CSV lines: values separated by ",",
 * each line ending in "\n", into out, which holds capacity bytes; enough is
 * lvca_format_capacity(rows * cols). Returns the number of bytes written,
 * or (size_t)-1, with nothing useful in out, if capacity is too small. */
size_t lvca_format_rows(const double *values, size_t rows, size_t cols, char *out, size_t capacity)
{
    char *p = out;
    for (size_t i = 0; i < rows; i++) {
        for (size_t j = 0; j < cols; j++) {
            if ((size_t)(out + capacity - p) < LVCA_FORMAT_RESERVE) return (size_t)-1;
            p = format_double(*values++, p);
            *p++ = ',';
        }
        if (cols) p[-1] = '\n';
    }
    return (size_t)(p - out);
}
