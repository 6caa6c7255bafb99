/* sin, cos and hypot for the replay builds, the one implementation the host and the Cortex-M
 * images both link (in place of glibc's and newlib's, which differ in the last bits: glibc's are
 * correctly rounded, newlib's are fdlibm's). The law calls them only in its designs (design.c:
 * the poles' exp(s Ts) = r (cos, sin), the Householder reflections' and the observer's hypot).
 * exp, log and pow need none: newlib's double-precision FPU build has the same Arm
 * optimized-routines code as glibc (bit-equal, measured: native/embedded/budgets.py); sqrt is
 * IEEE's correctly rounded square root everywhere; nearbyint, floor, ceil, round, copysign, ldexp
 * and fabs are exact.
 *
 * Only IEEE's basic operations, in a fixed order (built with -ffp-contract=off): the same bits on
 * every IEEE machine. Accuracy about 1 ulp: Cody-Waite reduction by pi/2 in three parts (exact
 * for |x| < 2^20 pi/2; beyond that the reduction loses bits - the law's arguments are below 1),
 * Taylor polynomials on [-pi/4, pi/4] to x^17 and x^16 (truncation below 0.5 ulp). The constants
 * are pi/2 split into 33, 33 and 53 bits and 1/n! correctly rounded. Not built into the FMUs,
 * which keep their platform's libm (their twin tests compare within tolerances). */
#include <math.h>

static const double PIO2_HI = 1.5707963267341256;       /* 0x1.921fb544p+0: 33 bits */
static const double PIO2_MID = 6.077100506303966e-11;   /* 0x1.0b4611a6p-34: 33 bits */
static const double PIO2_LO = 2.0222662487959506e-21;
static const double TWO_OVER_PI = 0.6366197723675814;

/* sin and cos on [-pi/4, pi/4] */
static double sin_kernel(double r)
{
    double z = r * r;
    double p = -7.647163731819816e-13 + z * 2.8114572543455206e-15;
    p = 1.6059043836821613e-10 + z * p;
    p = -2.505210838544172e-08 + z * p;
    p = 2.7557319223985893e-06 + z * p;
    p = -0.0001984126984126984 + z * p;
    p = 0.008333333333333333 + z * p;
    p = -0.16666666666666666 + z * p;
    return r + r * (z * p);
}

static double cos_kernel(double r)
{
    double z = r * r;
    double p = -1.1470745597729725e-11 + z * 4.779477332387385e-14;
    p = 2.08767569878681e-09 + z * p;
    p = -2.755731922398589e-07 + z * p;
    p = 2.48015873015873e-05 + z * p;
    p = -0.001388888888888889 + z * p;
    p = 0.041666666666666664 + z * p;
    return (1.0 - 0.5 * z) + z * (z * p);
}

/* x = n pi/2 + r, |r| <= pi/4 about; returns n mod 4 */
static int reduce(double x, double *r)
{
    double n;
    if (fabs(x) <= 0.7853981633974483) {
        *r = x;
        return 0;
    }
    n = nearbyint(x * TWO_OVER_PI);
    *r = ((x - n * PIO2_HI) - n * PIO2_MID) - n * PIO2_LO;
    return (int)((long long)n & 3);
}

double sin(double x)
{
    double r;
    if (!isfinite(x)) return x - x;
    switch (reduce(x, &r)) {
    case 0: return sin_kernel(r);
    case 1: return cos_kernel(r);
    case 2: return -sin_kernel(r);
    default: return -cos_kernel(r);
    }
}

double cos(double x)
{
    double r;
    if (!isfinite(x)) return x - x;
    switch (reduce(x, &r)) {
    case 0: return cos_kernel(r);
    case 1: return -sin_kernel(r);
    case 2: return -cos_kernel(r);
    default: return sin_kernel(r);
    }
}

/* GCC may join sin(x) and cos(x) of one x into a call of sincos (glibc hosts) */
void sincos(double x, double *s, double *c);
void sincos(double x, double *s, double *c)
{
    *s = sin(x);
    *c = cos(x);
}

double hypot(double x, double y)
{
    double a = fabs(x), b = fabs(y), t, q;
    if (isinf(a) || isinf(b)) return INFINITY;
    if (isnan(a) || isnan(b)) return a + b;
    if (a < b) {
        t = a;
        a = b;
        b = t;
    }
    if (b == 0.0) return a;
    q = b / a;
    return a * sqrt(1.0 + q * q);
}
