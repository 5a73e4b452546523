/* fuzz_params.c: libFuzzer harness of the INI parameter-file reader
 * (pf_params_read_string, src/params_ini.c + src/params.c): sections, keys,
 * numbers with units and `fit LO HI`. Invariants: a failure has a known
 * status and a one-line message naming a line inside the input; a success
 * has finite values inside their bounds, passes pf_params_validate, and
 * pf_params_write reads back to bit-identical values. pf_model_check runs
 * on every accepted set (it may fail, never crash). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"
#include "pulsefit/model.h"
#include "pulsefit/params.h"

/* Every parameter of p, in file order, through fn. */
static void pf_fuzz_each_param(const struct pf_params *p,
                               void (*fn)(const struct pf_param *a, void *u), void *u) {
  for (int s = 0; s < p->n_sites; s++)
    for (int k = 0; k < PF_SITE_NKEYS; k++) fn(&p->site[s].p[k], u);
  for (int k = 0; k < PF_SOL_NKEYS; k++) fn(&p->sol.p[k], u);
  for (int t = 0; t < p->n_terms; t++)
    for (int k = 0; k < PF_TERM_NKEYS; k++) fn(&p->term[t].p[k], u);
}

static void pf_fuzz_check_param(const struct pf_param *a, void *u) {
  (void)u;
  PF_FUZZ_CHECK(isfinite(a->value), "accepted values are finite");
  if (a->is_free) {
    PF_FUZZ_CHECK(isfinite(a->lo) && isfinite(a->hi), "bounds are finite");
    PF_FUZZ_CHECK(a->lo <= a->hi, "bounds are ordered");
  }
}

/* Collects the values of a parameter set into a flat array. */
struct pf_fuzz_vals {
  double v[(PF_MAX_SITES * PF_SITE_NKEYS + PF_SOL_NKEYS + PF_MAX_TERMS * PF_TERM_NKEYS) * 3];
  int is_free[PF_MAX_SITES * PF_SITE_NKEYS + PF_SOL_NKEYS + PF_MAX_TERMS * PF_TERM_NKEYS];
  int n, nf;
};

static void pf_fuzz_collect(const struct pf_param *a, void *u) {
  struct pf_fuzz_vals *c = u;
  c->v[c->n++] = a->value;
  c->v[c->n++] = a->is_free ? a->lo : 0;
  c->v[c->n++] = a->is_free ? a->hi : 0;
  c->is_free[c->nf++] = a->is_free;
}

/* pf_params_write, then read back: the same numbers, bit for bit. */
static void pf_fuzz_roundtrip(const struct pf_params *p) {
  char *text = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&text, &len);
  if (f == NULL) abort();
  enum pf_status st = pf_params_write(p, f);
  fclose(f);
  PF_FUZZ_CHECK(st == PF_OK, "an accepted set can be written");
  struct pf_params *back = malloc(sizeof *back);
  struct pf_error err = {0};
  if (back == NULL) abort();
  st = pf_params_read_string(text, "roundtrip.ini", back, &err);
  if (st != PF_OK) fprintf(stderr, "written:\n%s\nread back: %s\n", text, err.msg);
  PF_FUZZ_CHECK(st == PF_OK, "what pf_params_write writes reads back");
  static struct pf_fuzz_vals a, b;
  memset(&a, 0, sizeof a);
  memset(&b, 0, sizeof b);
  pf_fuzz_each_param(p, pf_fuzz_collect, &a);
  pf_fuzz_each_param(back, pf_fuzz_collect, &b);
  PF_FUZZ_CHECK(a.n == b.n, "the same parameters read back");
  PF_FUZZ_CHECK(memcmp(a.v, b.v, sizeof a.v) == 0, "values read back bit-identical");
  PF_FUZZ_CHECK(memcmp(a.is_free, b.is_free, sizeof a.is_free) == 0,
                "fit marks read back");
  free(back);
  free(text);
}

/* One input: the bytes as a parameter file (up to the first NUL). */
static int pf_fuzz_params_one(const uint8_t *data, size_t size) {
  char *text = malloc(size + 1);
  struct pf_params *p = malloc(sizeof *p);
  if (text == NULL || p == NULL) abort();
  memcpy(text, data, size);
  text[size] = '\0';
  long n_lines = 1;
  for (size_t i = 0; i < size && text[i]; i++) n_lines += text[i] == '\n';
  struct pf_error err = {0};
  enum pf_status st = pf_params_read_string(text, "fuzz.ini", p, &err);
  if (st != PF_OK) {
    pf_fuzz_check_failure(st, &err);
    PF_FUZZ_CHECK(err.line <= n_lines, "the line named is inside the input");
  } else {
    pf_fuzz_each_param(p, pf_fuzz_check_param, NULL);
    PF_FUZZ_CHECK(pf_params_validate(p, &err) == PF_OK, "accepted sets validate");
    pf_fuzz_roundtrip(p);
    st = pf_model_check(p, &err);
    if (st != PF_OK) pf_fuzz_check_failure(st, &err);
  }
  free(p);
  free(text);
  return 0;
}

#ifndef PF_FUZZ_IN_TEST
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  return pf_fuzz_params_one(data, size);
}
#endif
