/* Geometry of the 4-pole magnet and the virtual quantities of eq. (1), as maglev/geometry.py.
 *
 * Pole k sits at d (S_A[k], S_B[k]); gap_k = z - x_k theta - y_k phi. Eq. (1): pole quantities
 * x = T (v_z, v_alpha, v_beta), T's rows (1, S_A[k], S_B[k]); virtual quantities T^T x / 4.
 */
#ifndef MAGLEV_GEOMETRY_H
#define MAGLEV_GEOMETRY_H

/** Signs of the poles' positions along the alpha axis (x), poles 1..4. */
extern const double MGL_S_A[4];
/** Signs of the poles' positions along the beta axis (y), poles 1..4. */
extern const double MGL_S_B[4];

/** Virtual (z, alpha, beta) components of four pole values: T^T x / 4. */
void mgl_to_virtual(const double x[4], double v[3]);
/** Four pole values from virtual ones, eq. (1): T (vz, va, vb). */
void mgl_to_poles(double vz, double va, double vb, double x[4]);
/** Gaps of poles 1..4 [m] for centre gap z [m] and tilts theta, phi [rad]. */
void mgl_pole_gaps(double z, double theta, double phi, double d, double gaps[4]);
/** Least-squares (z, theta, phi) [m, rad, rad] from four pole gaps. */
void mgl_pose_from_gaps(const double gaps[4], double d, double pose[3]);

#endif
