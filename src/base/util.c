/* util.c: the shared utilities of util.h (the median and quantiles are in
 * stats_gsl.c, the GSL adapter). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "base/util.h"

int pf_cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

double pf_now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* splitmix64's output function (Steele, Lea, Flood 2014): a bijection of
 * 64-bit words that scatters neighbouring inputs. */
static unsigned long long mix64(unsigned long long z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/* The state is a hash of (seed, stream). It was seed * 0x9E37... + stream,
 * and since each draw adds 0x9E37..., seed s + 1 gave seed s's sequence
 * shifted by one draw: consecutive seeds (a fit's --seed and its
 * confirmation runs' seed + 1.., recover --random's cases) drew the same
 * numbers, one place apart. */
void pf_rng_seed(struct pf_rng *r, unsigned long long seed, unsigned long long stream) {
  r->s = mix64(mix64(seed) ^ (stream * 0xD1B54A32D192ED03ULL));
}

double pf_rng_uniform(struct pf_rng *r) {
  unsigned long long z = mix64(r->s += 0x9E3779B97F4A7C15ULL);
  return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

double pf_rng_normal(struct pf_rng *r) {
  double u1 = 1.0 - pf_rng_uniform(r), u2 = pf_rng_uniform(r);
  return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

int pf_grow(void *pp, size_t *cap, size_t need, size_t elem) {
  if (need <= *cap) return 0;
  if (elem == 0) return -1;
  size_t nc = *cap ? *cap : 16;
  while (nc < need) {
    if (nc > SIZE_MAX / 2) return -1;
    nc *= 2;
  }
  if (nc > SIZE_MAX / elem) return -1;
  void *p;
  memcpy(&p, pp, sizeof p);
  void *np = realloc(p, nc * elem);
  if (np == NULL) return -1;
  memcpy(pp, &np, sizeof np);
  *cap = nc;
  return 0;
}
