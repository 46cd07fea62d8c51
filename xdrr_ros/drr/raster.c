/* Copyright 2026 xdrr_ros authors. Apache-2.0.
 *
 * CPU rasteriser of the two-layer mesh DRR (paper Eq. 2), the "cpu" backend of xdrr_ros.drr.renderer.
 * Same rules as the GL backend: pixel centres at integer (u, v), coverage by exact integer edge functions on
 * vertices snapped to 1/256 pixel with a top-left tie rule (shared edges are covered exactly once, so every
 * closed layer's signs cancel), sign -1 where the triangle faces the source (negative signed area in (u, v)),
 * +1 otherwise, value alpha * (w - w_ref) with 1/w interpolated linearly in screen space (exact perspective),
 * summed in double and multiplied by the per-pixel ray length per unit depth g(u, v) at the end.
 *
 * Built at install time as the extension xdrr_ros.drr._raster (setup.py) and loaded with ctypes by
 * xdrr_ros/drr/cpu_raster.py; no Python API used, so the caller can run several calls in parallel threads
 * (ctypes releases the GIL).
 */
#include "raster.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define SUB 256            /* sub-pixel steps per pixel */
#define PAD 4              /* accumulator row padding: 4-wide blocks may run past the last pixel */

typedef struct {
    int64_t x, y;          /* projection snapped to 1/SUB pixel */
    double p[3];           /* u, v (unsnapped), 1 / w */
} vert_t;

typedef int64_t v4i __attribute__((vector_size(32)));
typedef double v4d __attribute__((vector_size(32)));
typedef double v4d_u __attribute__((vector_size(32), aligned(8)));   /* unaligned access */
#define MAX_COORD 1048576.0 /* |u|, |v| limit (pixels) keeping edge products inside int64 */

/* rows: n_img x 4 x 4 doubles (u*w row, v*w row, w row, w - w_ref row acting on local homogeneous points);
 * view_of: n_img view index into g (V x H x W floats); base: nv x 3 doubles; modes: k x nv x 3 doubles;
 * coefs: n_img x k doubles (ignored when k == 0); faces: nf x 3 ints, faces < n_outer_faces have alpha_outer.
 * out: n_img x H x W floats. Returns an xdrr_raster_status (raster.h). */
int xdrr_raster(int n_img, const double *rows, const int *view_of, int nv, const double *base, int k,
                const double *modes, const double *coefs, int nf, const int *faces, int n_outer_faces,
                double alpha_outer, double alpha_inner, int width, int height, const float *g, float *out)
{
    vert_t *vx = malloc(sizeof(vert_t) * (size_t)nv);
    const size_t stride = (size_t)width + PAD;
    double *acc = malloc(sizeof(double) * stride * height);
    int status = XDRR_RASTER_OK;
    if (!vx || !acc) {
        status = XDRR_RASTER_OUT_OF_MEMORY;
        goto done;
    }
    for (int img = 0; img < n_img && status == XDRR_RASTER_OK; ++img) {
        const double *r = rows + 16 * (size_t)img;
        const double w_ref = r[11] - r[15];
        const double *c = coefs + (size_t)img * (k > 0 ? k : 0);
        for (int i = 0; i < nv; ++i) {
            double p0 = base[3 * i], p1 = base[3 * i + 1], p2 = base[3 * i + 2];
            for (int m = 0; m < k; ++m) {
                const double *md = modes + ((size_t)m * nv + i) * 3;
                p0 += c[m] * md[0];
                p1 += c[m] * md[1];
                p2 += c[m] * md[2];
            }
            double x = r[0] * p0 + r[1] * p1 + r[2] * p2 + r[3];
            double y = r[4] * p0 + r[5] * p1 + r[6] * p2 + r[7];
            double w = r[8] * p0 + r[9] * p1 + r[10] * p2 + r[11];
            if (!(w > 0.0)) {
                status = XDRR_RASTER_BEHIND_SOURCE;
                break;
            }
            double iw = 1.0 / w;
            double u = x * iw, v = y * iw;
            if (!(fabs(u) < MAX_COORD && fabs(v) < MAX_COORD)) {
                status = XDRR_RASTER_COORDINATES_TOO_LARGE;
                break;
            }
            vx[i].x = (int64_t)llrint(u * SUB);
            vx[i].y = (int64_t)llrint(v * SUB);
            vx[i].p[0] = u;
            vx[i].p[1] = v;
            vx[i].p[2] = iw;
        }
        if (status)
            break;
        memset(acc, 0, sizeof(double) * stride * height);
        for (int t = 0; t < nf; ++t) {
            const vert_t *A = vx + faces[3 * t], *B = vx + faces[3 * t + 1], *C = vx + faces[3 * t + 2];
            int64_t ax = A->x, ay = A->y, bx = B->x, by = B->y, cx = C->x, cy = C->y;
            int64_t minx = ax < bx ? (ax < cx ? ax : cx) : (bx < cx ? bx : cx);
            int64_t maxx = ax > bx ? (ax > cx ? ax : cx) : (bx > cx ? bx : cx);
            int64_t miny = ay < by ? (ay < cy ? ay : cy) : (by < cy ? by : cy);
            int64_t maxy = ay > by ? (ay > cy ? ay : cy) : (by > cy ? by : cy);
            /* pixel centres p * SUB inside the bounding box, clamped to the image; most tiny triangles that
             * cover no pixel centre stop here */
            int64_t u0 = minx <= 0 ? 0 : (minx + SUB - 1) / SUB;
            int64_t v0 = miny <= 0 ? 0 : (miny + SUB - 1) / SUB;
            int64_t u1 = maxx < 0 ? -1 : maxx / SUB;
            int64_t v1 = maxy < 0 ? -1 : maxy / SUB;
            if (u1 > width - 1) u1 = width - 1;
            if (v1 > height - 1) v1 = height - 1;
            if (u0 > u1 || v0 > v1)
                continue;
            int64_t area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
            if (area == 0)
                continue;
            double sign = 1.0;                        /* positive area: faces away from the source (leaving) */
            const double *pa = A->p, *pb = B->p, *pc = C->p;
            if (area < 0) {                           /* faces the source (entering): make it counter-clockwise */
                int64_t tx = bx, ty = by;
                bx = cx; by = cy; cx = tx; cy = ty;
                const double *tp = pb; pb = pc; pc = tp;
                area = -area;
                sign = -1.0;
            }
            /* Edge functions E_xy(p) = (y - x) x (p - x); inside: all >= 0 (after the tie bias). */
            int64_t e0x = cx - bx, e0y = cy - by;     /* edge b->c, weight of a */
            int64_t e1x = ax - cx, e1y = ay - cy;     /* edge c->a, weight of b */
            int64_t e2x = bx - ax, e2y = by - ay;     /* edge a->b, weight of c */
            /* top-left rule: include E == 0 only for edges with dy > 0, or dy == 0 and dx < 0 */
            int64_t bias0 = (e0y > 0 || (e0y == 0 && e0x < 0)) ? 0 : -1;
            int64_t bias1 = (e1y > 0 || (e1y == 0 && e1x < 0)) ? 0 : -1;
            int64_t bias2 = (e2y > 0 || (e2y == 0 && e2x < 0)) ? 0 : -1;
            int64_t px = u0 * SUB, py = v0 * SUB;
            int64_t r0 = e0x * (py - by) - e0y * (px - bx);
            int64_t r1 = e1x * (py - cy) - e1y * (px - cx);
            int64_t r2 = e2x * (py - ay) - e2y * (px - ax);
            const int64_t du0 = -e0y * SUB, du1 = -e1y * SUB, du2 = -e2y * SUB;
            const int64_t dv0 = e0x * SUB, dv1 = e1x * SUB, dv2 = e2x * SUB;
            const double alpha = t < n_outer_faces ? alpha_outer : alpha_inner;
            const double s = sign * alpha;
            /* 1/w is affine in (u, v): its plane through the unsnapped vertex projections (exact geometry);
             * barycentrics of the snapped triangle if that plane is numerically degenerate. */
            double eu1 = pb[0] - pa[0], ev1 = pb[1] - pa[1], eu2 = pc[0] - pa[0], ev2 = pc[1] - pa[1];
            double df1 = pb[2] - pa[2], df2 = pc[2] - pa[2];
            double det = eu1 * ev2 - eu2 * ev1;
            double ga, gb, f00;
            if (det > 1e-9 * (fabs(eu1 * ev2) + fabs(eu2 * ev1)) && det > 1e-12) {
                double inv_det = 1.0 / det;
                ga = (df1 * ev2 - df2 * ev1) * inv_det;
                gb = (eu1 * df2 - eu2 * df1) * inv_det;
                f00 = pa[2] + ga * ((double)u0 - pa[0]) + gb * ((double)v0 - pa[1]);
            } else {
                /* snapped barycentrics: f = fa + (E_ca * dfb + E_ab * dfc) / area, E linear in (u, v) */
                double dfb = pb[2] - pa[2], dfc = pc[2] - pa[2], inv_area = 1.0 / (double)area;
                ga = ((double)du1 * dfb + (double)du2 * dfc) * inv_area;
                gb = ((double)dv1 * dfb + (double)dv2 * dfc) * inv_area;
                f00 = pa[2] + ((double)r1 * dfb + (double)r2 * dfc) * inv_area;
            }
            /* rows of the bounding box, 4 pixels at a time: lanes outside the triangle (or past u1) add 0 */
            const v4i lane = {0, 1, 2, 3};
            const v4i s0 = {0, du0, 2 * du0, 3 * du0}, s1 = {0, du1, 2 * du1, 3 * du1};
            const v4i s2 = {0, du2, 2 * du2, 3 * du2};
            const v4d fl = {0.0, ga, 2.0 * ga, 3.0 * ga};
            const v4d sv = {s, s, s, s}, wr = {w_ref, w_ref, w_ref, w_ref};
            const v4d one = {1.0, 1.0, 1.0, 1.0};
            const int64_t n_u = u1 - u0 + 1;
            for (int64_t v = v0; v <= v1; ++v) {
                double *row = acc + (size_t)v * stride;
                v4i q0 = (r0 + bias0) + s0, q1 = (r1 + bias1) + s1, q2 = (r2 + bias2) + s2;
                v4d f = (f00 + gb * (double)(v - v0)) + fl;
                v4i left = n_u - lane;                          /* > 0 while the lane is inside the box */
                for (int64_t u = u0; u <= u1; u += 4) {
                    v4i inside = ((q0 | q1 | q2) >= 0) & (left > 0);
                    v4d val = sv * (one / f - wr);
                    v4d add = (v4d)((v4i)val & inside);
                    *(v4d_u *)(row + u) += add;
                    q0 += 4 * du0;
                    q1 += 4 * du1;
                    q2 += 4 * du2;
                    f += 4.0 * ga;
                    left -= 4;
                }
                r0 += dv0;
                r1 += dv1;
                r2 += dv2;
            }
        }
        const float *gv = g + (size_t)view_of[img] * width * height;
        float *o = out + (size_t)img * width * height;
        for (int v = 0; v < height; ++v)
            for (int u = 0; u < width; ++u)
                o[(size_t)v * width + u] = (float)(acc[(size_t)v * stride + u] * gv[(size_t)v * width + u]);
    }
done:
    free(vx);
    free(acc);
    return status;
}
