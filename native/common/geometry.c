/* Eq. (1) of the paper, as maglev/geometry.py (same order of operations). */
#include "geometry.h"

const double MGL_S_A[4] = {-1.0, +1.0, +1.0, -1.0};
const double MGL_S_B[4] = {-1.0, -1.0, +1.0, +1.0};

void mgl_to_virtual(const double x[4], double v[3])
{
    double a = x[0], b = x[1], c = x[2], e = x[3];
    v[0] = (a + b + c + e) * 0.25;
    v[1] = (-a + b + c - e) * 0.25;
    v[2] = (-a - b + c + e) * 0.25;
}

void mgl_to_poles(double vz, double va, double vb, double x[4])
{
    x[0] = vz - va - vb;
    x[1] = vz + va - vb;
    x[2] = vz + va + vb;
    x[3] = vz - va + vb;
}

void mgl_pole_gaps(double z, double theta, double phi, double d, double gaps[4])
{
    int k;
    for (k = 0; k < 4; k++)
        gaps[k] = z - d * MGL_S_A[k] * theta - d * MGL_S_B[k] * phi;
}

void mgl_pose_from_gaps(const double gaps[4], double d, double pose[3])
{
    double v[3];
    mgl_to_virtual(gaps, v);
    pose[0] = v[0];
    pose[1] = -v[1] / d;
    pose[2] = -v[2] / d;
}
