/* One implementation of the C library's inexact functions the native FMUs call (exp, log, log2,
   log10, pow, sin, cos, sincos, hypot), from IEEE operations only (+ - * /, sqrt, and the exact
   frexp, ldexp, nearbyint): linked into a Linux and a Windows build of the same sources, it leaves
   them no arithmetic of their own. Accurate to a few ulp; a test of equality, not of accuracy. */
#include <math.h>
static const double LN2_HI = 6.93147180369123816490e-01, LN2_LO = 1.90821492927058770002e-10;
static const double PIO2_HI = 1.57079632673412561417e+00, PIO2_LO = 6.07710050650619224932e-11;
double exp(double x)
{
    double k, r, term = 1.0, sum = 1.0;
    int n;
    if (x != x) return x;
    if (x > 709.8) return HUGE_VAL;
    if (x < -745.2) return 0.0;
    k = nearbyint(x / 6.93147180559945309417e-01);
    r = (x - k * LN2_HI) - k * LN2_LO;
    for (n = 1; n < 30; n++) { term = term * r / n; sum += term; }
    return ldexp(sum, (int)k);
}
double log(double x)
{
    int e, n;
    double m, s, s2, term, sum;
    if (x != x || x < 0.0) return NAN;
    if (x == 0.0) return -HUGE_VAL;
    if (x == HUGE_VAL) return x;
    m = frexp(x, &e);
    if (m < 7.07106781186547524401e-01) { m *= 2.0; e--; }
    s = (m - 1.0) / (m + 1.0);
    s2 = s * s;
    term = s;
    sum = 0.0;
    for (n = 1; n < 60; n += 2) { sum += term / n; term *= s2; }
    return 2.0 * sum + e * LN2_LO + e * LN2_HI;
}
double log2(double x) { return log(x) / 6.93147180559945309417e-01; }
double log10(double x) { return log(x) / 2.30258509299404568402e+00; }
double pow(double x, double y)
{
    double r = 1.0, b = x;
    long n;
    if (y == 0.0) return 1.0;
    if (y == nearbyint(y) && fabs(y) < 1024.0) {
        for (n = (long)fabs(y); n > 0; n >>= 1) { if (n & 1) r *= b; b *= b; }
        return y < 0.0 ? 1.0 / r : r;
    }
    if (x < 0.0) return NAN;
    if (x == 0.0) return y > 0.0 ? 0.0 : HUGE_VAL;
    return exp(y * log(x));
}
static double sin_kernel(double r) { double t = r, s = r, r2 = r * r; int n; for (n = 3; n < 40; n += 2) { t = -t * r2 / ((n - 1) * n); s += t; } return s; }
static double cos_kernel(double r) { double t = 1.0, s = 1.0, r2 = r * r; int n; for (n = 2; n < 40; n += 2) { t = -t * r2 / ((n - 1) * n); s += t; } return s; }
static int reduce(double x, double *r)
{
    double k = nearbyint(x / 1.57079632679489661923);
    *r = (x - k * PIO2_HI) - k * PIO2_LO;
    return (int)((long long)k & 3);
}
double sin(double x)
{
    double r;
    switch (reduce(x, &r)) { case 0: return sin_kernel(r); case 1: return cos_kernel(r); case 2: return -sin_kernel(r); default: return -cos_kernel(r); }
}
double cos(double x)
{
    double r;
    switch (reduce(x, &r)) { case 0: return cos_kernel(r); case 1: return -sin_kernel(r); case 2: return -cos_kernel(r); default: return sin_kernel(r); }
}
void sincos(double x, double *s, double *c) { *s = sin(x); *c = cos(x); }
double hypot(double x, double y) { x = fabs(x); y = fabs(y); return __builtin_sqrt(x * x + y * y); }
