/* Copyright 2026 xdrr_ros authors. Apache-2.0.
 *
 * Interface of the CPU rasteriser (raster.c). The status codes are mirrored by
 * xdrr_ros.drr.cpu_raster.RasterStatus (a test checks that both agree).
 */
#ifndef XDRR_RASTER_H
#define XDRR_RASTER_H

enum xdrr_raster_status {
    XDRR_RASTER_OK = 0,
    XDRR_RASTER_COORDINATES_TOO_LARGE = 1, /* a vertex projects more than MAX_COORD pixels out */
    XDRR_RASTER_OUT_OF_MEMORY = 2,         /* malloc failed */
    XDRR_RASTER_BEHIND_SOURCE = 3          /* a vertex has w <= 0 */
};

int xdrr_raster(int n_img, const double *rows, const int *view_of, int nv, const double *base, int k,
                const double *modes, const double *coefs, int nf, const int *faces, int n_outer_faces,
                double alpha_outer, double alpha_inner, int width, int height, const float *g, float *out);

#endif
