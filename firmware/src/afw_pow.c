/* x ** y for the accuracy kind's accuracy kappa = alpha * (e / eps0) ** -nu and the GA
 * tournament's (1 - tau) ** n (controllers/_xcs_kernels.py _accuracy, _select): the same
 * double, bit for bit, as the C library's pow that Python's ** (and numba's) calls on the
 * host, without a maths library.
 *
 * The host's pow (glibc 2.28 and later; musl and Arm's optimized-routines have the same
 * algorithm) is not correctly rounded (within 0.52 ULP), so the onboard learner computes
 * exactly its steps: log(x) as hi + lo, x = 2^k z with z in [0x1.69555p-1, 0x1.69555p0) and
 * log(z) = log(c) + log1p(r), r = z/c - 1 exact, over 128 subintervals (POW_LOG_T); then
 * exp(y log x) = 2^(j/128) (1 + t) (POW_EXP_T) times a polynomial in the rest. The tables
 * are generated from their definitions (tools/gen_pow_tables.py).
 *
 * glibc on an x86-64 with FMA and AVX2 runs its FMA build (an ifunc), compiled with
 * contraction: every a * b + c whose product has no other use in its block is one fused
 * multiply-add, rounded once. AFW_POW_FMA=1 (the default) computes those as fma_(): the
 * exact product (Dekker) and one rounding of the three-term sum (Boldo & Melquiond's
 * emulation through rounding to odd), exact wherever the operands are far from overflow
 * and their products from underflow, as here; measured against Python's ** on this
 * machine (tests/test_firmware_accuracy.py). AFW_POW_FMA=0 is the build without FMA
 * (glibc on a CPU without it, musl): its own splitting, no fused operations (not checked
 * here: this machine's Python runs the FMA build). Only the learner's domain is
 * needed: x >= 0 and y finite (x >= 1 with y < 0 for kappa, x in [0, 1) with y a whole
 * number for the tournament); x < 0 gives NaN. */
#include "afw_internal.h"

#ifndef AFW_POW_FMA
#define AFW_POW_FMA 1
#endif

#include "afw_pow_tables.h"

#define POW_OFF UINT64_C(0x3fe6955500000000)
#define SIGN UINT64_C(0x8000000000000000)

static uint64_t bits_of(double d)
{
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    return u;
}

static double double_of(uint64_t u)
{
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

/* log1p's polynomial beyond r - r^2 / 2 (the scaled coefficients of the host's pow) */
static const double LOG_A[7] = {-0x1p-1,
                                0x1.555555555556p-2 * -2,
                                -0x1.0000000000006p-2 * -2,
                                0x1.999999959554ep-3 * 4,
                                -0x1.555555529a47ap-3 * 4,
                                0x1.2495b9b4845e9p-3 * -8,
                                -0x1.0002b8b263fc3p-3 * -8};
static const double LN2_HI = 0x1.62e42fefa3800p-1, LN2_LO = 0x1.ef35793c76730p-45;
static const double EXP_INVLN2N = 0x1.71547652b82fep0 * 128.0;
static const double EXP_SHIFT = 0x1.8p52;
static const double EXP_NEGLN2HI = -0x1.62e42fefa0000p-8, EXP_NEGLN2LO = -0x1.cf79abc9e3b3ap-47;
static const double EXP_C2 = 0x1.ffffffffffdbdp-2, EXP_C3 = 0x1.555555555543cp-3,
                    EXP_C4 = 0x1.55555cf172b91p-5, EXP_C5 = 0x1.1111167a4d017p-7;

#if AFW_POW_FMA
/* a * b - p exactly, p = round(a * b) (Veltkamp's split, Dekker's product: exact while
 * the operands are far from overflow and the error from underflow, as here) */
static double product_error(double a, double b, double p)
{
    const double split = 134217729.0; /* 2^27 + 1 */
    double ca = split * a, cb = split * b;
    double ah = ca - (ca - a), al = a - ah, bh = cb - (cb - b), bl = b - bh;
    return ((ah * bh - p) + ah * bl + al * bh) + al * bl;
}

/* s + e = a + b exactly (Knuth's two-sum) */
static double two_sum(double a, double b, double *e)
{
    double s = a + b, bb = s - a;
    *e = (a - (s - bb)) + (b - bb);
    return s;
}

/* a + b rounded to odd: the neighbour with an odd last bit when a + b is not a double */
static double add_odd(double a, double b)
{
    double e, s = two_sum(a, b, &e);
    uint64_t u;
    if (e == 0.0)
        return s;
    u = bits_of(s);
    if ((u & 1u) == 0)
        u = ((e > 0.0) == (s > 0.0)) ? u + 1u : u - 1u; /* away from, or towards, zero */
    return double_of(u);
}

/* fma(a, b, c): a * b + c rounded once (Boldo & Melquiond 2008: the exact product, a
 * two-sum with c, the low parts added rounded to odd, then one rounding) */
static double fma_(double a, double b, double c)
{
    double uh = a * b, ul, th, tl;
    if (uh == 0.0 || c != c || uh - uh != 0.0)
        return uh + c;
    ul = product_error(a, b, uh);
    th = two_sum(c, uh, &tl);
    return th + add_odd(tl, ul);
}
#define FMA(a, b, c) fma_(a, b, c)
#else
#define FMA(a, b, c) ((a) * (b) + (c))
#endif

/* log(x) = hi + *tail, ix the bits of a positive normal x */
static double log_parts(uint64_t ix, double *tail)
{
    uint64_t tmp = ix - POW_OFF, iz;
    unsigned i = (unsigned)((tmp >> 45) % 128u);
    int64_t k = (int64_t)tmp >> 52; /* arithmetic: the exponent may be negative */
    double z, kd, invc, logc, logctail, r, t1, t2, lo1, lo2, ar, ar2, ar3, hi, lo3, lo4, p;
    double lo, y;
    iz = ix - (tmp & (UINT64_C(0xfff) << 52));
    z = double_of(iz);
    kd = (double)k;
    invc = POW_LOG_T[i][0];
    logc = POW_LOG_T[i][1];
    logctail = POW_LOG_T[i][2];
#if AFW_POW_FMA
    {
        /* z * invc - 1 is a double (1/c has few bits): its exact value, in two exact parts */
        double zhi = double_of((iz + (UINT64_C(1) << 31)) & ~((UINT64_C(1) << 32) - 1u));
        r = (zhi * invc - 1.0) + (z - zhi) * invc;
    }
    (void)0;
#else
    double zhi = double_of((iz + (UINT64_C(1) << 31)) & ~((UINT64_C(1) << 32) - 1u));
    double zlo = z - zhi;
    double rhi = zhi * invc - 1.0;
    double rlo = zlo * invc;
    r = rhi + rlo;
#endif
    t1 = FMA(kd, LN2_HI, logc);
    t2 = t1 + r;
    lo1 = FMA(kd, LN2_LO, logctail);
    lo2 = t1 - t2 + r;
    ar = LOG_A[0] * r;
    ar2 = r * ar;
    ar3 = r * ar2;
#if AFW_POW_FMA
    hi = t2 + ar2;
    lo3 = product_error(ar, r, ar2);
    lo4 = t2 - hi + ar2;
#else
    {
        double arhi = LOG_A[0] * rhi;
        double arhi2 = rhi * arhi;
        hi = t2 + arhi2;
        lo3 = rlo * (ar + arhi);
        lo4 = t2 - hi + arhi2;
    }
#endif
#if AFW_POW_FMA
    p = FMA(ar2, FMA(ar2, FMA(r, LOG_A[6], LOG_A[5]), FMA(r, LOG_A[4], LOG_A[3])),
            FMA(r, LOG_A[2], LOG_A[1]));
    lo = FMA(ar3, p, lo1 + lo2 + lo3 + lo4);
#else
    p = ar3 * (LOG_A[1] + r * LOG_A[2] +
               ar2 * (LOG_A[3] + r * LOG_A[4] + ar2 * (LOG_A[5] + r * LOG_A[6])));
    lo = lo1 + lo2 + lo3 + lo4 + p;
#endif
    y = hi + lo;
    *tail = hi - y + lo;
    return y;
}

static double fabs_(double d) { return d < 0.0 ? -d : d; }

/* scale (1 + tmp) where the scale's exponent may lie outside the normal range */
static double scaled(double tmp, uint64_t sbits, uint64_t ki)
{
    double scale, y;
    if ((ki & 0x80000000u) == 0) { /* k > 0: may overflow */
        sbits -= UINT64_C(1009) << 52;
        scale = double_of(sbits);
        return 0x1p1009 * FMA(scale, tmp, scale);
    }
    sbits += UINT64_C(1022) << 52; /* k < 0: may be subnormal */
    scale = double_of(sbits);
    y = scale + scale * tmp; /* not fused: scale * tmp has a use in another block */
    if (fabs_(y) < 1.0) { /* one rounding into the subnormal range */
        double hi, lo, one = y < 0.0 ? -1.0 : 1.0;
        lo = scale - y + scale * tmp;
        hi = one + y;
        lo = one - hi + y + lo;
        y = (hi + lo) - one;
        if (y == 0.0)
            y = double_of(sbits & SIGN);
    }
    return 0x1p-1022 * y;
}

/* exp(x + xtail) */
static double exp_parts(double x, double xtail)
{
    uint32_t abstop = (uint32_t)(bits_of(x) >> 52) & 0x7ffu;
    uint64_t ki, idx, top, sbits;
    double kd, z, r, r2, scale, tail, tmp;
    if (abstop - 0x3c9u >= 0x408u - 0x3c9u) { /* |x| < 2^-54 or |x| >= 512 */
        if (abstop - 0x3c9u >= 0x80000000u)
            return 1.0 + x;
        if (abstop >= 0x409u) /* |x| >= 1024 */
            return (bits_of(x) >> 63) ? 0.0 : double_of(UINT64_C(0x7ff0000000000000));
        abstop = 0;
    }
    z = FMA(EXP_INVLN2N, x, EXP_SHIFT); /* x * N/ln2 rounded to an integer */
    kd = z;
    ki = bits_of(kd);
    kd -= EXP_SHIFT;
    r = FMA(kd, EXP_NEGLN2LO, FMA(kd, EXP_NEGLN2HI, x));
    r += xtail;
    idx = 2u * (ki % 128u);
    top = ki << 45;
    tail = double_of(POW_EXP_T[idx]);
    sbits = POW_EXP_T[idx + 1u] + top;
    r2 = r * r;
    tmp = FMA(r2 * r2, FMA(r, EXP_C5, EXP_C4), FMA(r2, FMA(r, EXP_C3, EXP_C2), tail + r));
    if (abstop == 0)
        return scaled(tmp, sbits, ki);
    scale = double_of(sbits);
    return FMA(scale, tmp, scale);
}

double afw_pow(double x, double y)
{
    uint64_t ix = bits_of(x), iy = bits_of(y);
    uint32_t topx = (uint32_t)(ix >> 52), topy = (uint32_t)(iy >> 52) & 0x7ffu;
    double hi, lo, ehi, elo;
    if (y == 0.0 || x == 1.0)
        return 1.0;
    if (x == 0.0 && !(bits_of(x) >> 63)) /* +0: 0 for y > 0 (the tournament's 0 ** n) */
        return y > 0.0 ? 0.0 : double_of(UINT64_C(0x7ff0000000000000));
    if (!(x > 0.0) || y != y)
        return (x - x) / (x - x); /* NaN: outside the learner's domain (x < 0) */
    if (topx >= 0x7ffu) /* x = inf */
        return (iy >> 63) ? 0.0 : x;
    if (topy - 0x3beu >= 0x43eu - 0x3beu) { /* |y| < 2^-65 or |y| >= 2^63 (or inf) */
        if (topy < 0x3beu)
            return ix > bits_of(1.0) ? 1.0 + y : 1.0 - y;
        return (ix > bits_of(1.0)) == ((iy >> 63) == 0) ? double_of(UINT64_C(0x7ff0000000000000))
                                                        : 0.0;
    }
    if (topx == 0) { /* subnormal x: normalised, its exponent below the normal range */
        ix = bits_of(x * 0x1p52);
        ix -= UINT64_C(52) << 52;
    }
    hi = log_parts(ix, &lo);
#if AFW_POW_FMA
    ehi = y * hi;
    elo = FMA(y, lo, product_error(y, hi, ehi));
#else
    {
        double yhi = double_of(iy & ~((UINT64_C(1) << 27) - 1u));
        double ylo = y - yhi;
        double lhi = double_of(bits_of(hi) & ~((UINT64_C(1) << 27) - 1u));
        double llo = hi - lhi + lo;
        ehi = yhi * lhi;
        elo = ylo * lhi + y * llo;
    }
#endif
    return exp_parts(ehi, elo);
}
