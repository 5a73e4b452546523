/* pchip.h: the PCHIP kernel (pchip.c). Not a public header. */
#ifndef PULSEFIT_INPUT_PCHIP_H
#define PULSEFIT_INPUT_PCHIP_H

#include <stddef.h>

/* PCHIP interpolant of y[0..n-1] sampled at the strictly increasing x[]
 * (x NULL: x[i] = i), at xq; clamped to the end values outside. */
double pf_pchip(const double *x, const double *y, size_t n, double xq);

#endif
