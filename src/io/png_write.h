/* png_write.h: writing an 8-bit RGB image as PNG (internal; implemented
 * over libpng in png_libpng.c, the only file that includes <png.h>). The
 * plot adapter renders under its PLplot lock and encodes with this outside
 * it, so batch threads compress their plots in parallel. */
#ifndef PULSEFIT_PNG_WRITE_H
#define PULSEFIT_PNG_WRITE_H

#include <stdio.h>

#include "pulsefit/status.h"

/* Writes the width x height image rgb (3 bytes a pixel, rows top to
 * bottom, no padding) to f as PNG. PF_ERR_IO with libpng's message on
 * failure (err names path). Thread-safe: no shared state. */
enum pf_status pf_png_write_rgb(FILE *f, const char *path, int width, int height,
                                const unsigned char *rgb, struct pf_error *err);

#endif
