/* stats_gsl.c: the base layer's GSL adapter: the one median and quantile
 * definition of util.h (type 7, GSL statistics) and pf_init (status.h),
 * which turns GSL's aborting error handler off. */
#include <math.h>
#include <stdlib.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_statistics_double.h>

#include "base/util.h"
#include "pulsefit/status.h"

void pf_init(void) { gsl_set_error_handler_off(); }

double pf_quantile_sorted_type7(const double *x, size_t n, double p) {
  if (n == 0) return NAN;
  return gsl_stats_quantile_from_sorted_data(x, 1, n, fmin(fmax(p, 0.0), 1.0));
}

double pf_median_sorted(const double *x, size_t n) {
  return n == 0 ? NAN : gsl_stats_median_from_sorted_data(x, 1, n);
}

double pf_median(double *x, size_t n) {
  if (n > 1) qsort(x, n, sizeof *x, pf_cmp_double);
  return pf_median_sorted(x, n);
}
