/* util.h: the small utilities every layer shares (internal; util.c, and
 * stats_gsl.c for the median and quantiles). One definition of each, so
 * that no file keeps its own copy:
 *   pf_cmp_double   the qsort order of doubles
 *   pf_now_s        the monotonic clock
 *   pf_rng_*        the seeded generator (splitmix64 + Box-Muller)
 *   pf_grow         a growing array
 *   pf_median, pf_quantile_sorted_type7   the median and quantiles (GSL)
 * None keeps global state; all are safe to call from any thread on
 * distinct data. */
#ifndef PULSEFIT_UTIL_H
#define PULSEFIT_UTIL_H

#include <stddef.h>

/* qsort comparison of doubles, ascending (NaN compares equal to all: sort
 * only finite values). */
int pf_cmp_double(const void *a, const void *b);

/* Seconds on the monotonic clock (CLOCK_MONOTONIC), for elapsed times. */
double pf_now_s(void);

/* A seeded generator: splitmix64 (Steele, Lea & Flood 2014) for uniforms,
 * Box-Muller for normals. Plain state, no globals: one per thread or run. */
struct pf_rng {
  unsigned long long s;  /* state */
};

/* The streams of pf_rng_seed: the same seed gives different sequences in
 * different users (their values are those each user had before util.c). */
#define PF_RNG_STREAM_SYNTH 0x1234567ULL  /* synthetic noise, recovery starts */
#define PF_RNG_STREAM_FIT 12345ULL        /* the fit's random starts */
#define PF_RNG_STREAM_PROFILE 0x51EDULL   /* the global profile's fresh starts */

/* State = a hash of (seed, stream): different seeds, even neighbouring
 * ones, give unrelated sequences. */
void pf_rng_seed(struct pf_rng *r, unsigned long long seed, unsigned long long stream);
double pf_rng_uniform(struct pf_rng *r);  /* in [0, 1), 53 random bits */
double pf_rng_normal(struct pf_rng *r);   /* standard normal (one Box-Muller draw) */

/* Grows the array *pp (a pointer to a T *, elem = sizeof(T)) so that it
 * holds at least `need` elements: the capacity *cap doubles from 16 until
 * it is enough. *pp and *cap change only on success. Returns 0, or -1 when
 * out of memory, elem is 0 or the size would overflow (then *pp is unchanged and
 * still owned by the caller). */
int pf_grow(void *pp, size_t *cap, size_t need, size_t elem);

/* The median and the quantiles, one definition (stats_gsl.c, over GSL's
 * gsl_stats_median_from_sorted_data / gsl_stats_quantile_from_sorted_data):
 * the p-quantile of n sorted values is the linear interpolation at
 * h = (n - 1) p between x[floor h] and x[floor h + 1] (Hyndman & Fan's
 * type 7, the default of R's quantile() and numpy.quantile); the median is
 * its p = 0.5, which is the middle value for odd n and the mean of the two
 * middle values for even n. Both are NaN for n = 0; p is clamped to
 * [0, 1]. */
double pf_quantile_sorted_type7(const double *x, size_t n, double p);
double pf_median_sorted(const double *x, size_t n);
/* Sorts x[0..n-1] in place (finite values) and returns their median. */
double pf_median(double *x, size_t n);

#endif
