/* test_batch_settings.c: one list describes the fit options. For every
 * fit option of `pulsefit batch --help`, a batch (of an empty folder, so
 * no fit runs) given that option writes a summary.json whose settings
 * differ from the defaults' both in settings_sha256 (the resume hash) and
 * in the recorded settings themselves; and every one of them is in
 * `batch --help` and `fit --help`. (Before the list, --signal and --rate
 * changed the hash but were not recorded in summary.json.) */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "helpers.h"

/* The fit options with a value that is not the default. */
static const char *const OPTS[][2] = {
    {"--seed", "7"},       {"--tries", "2"},         {"--algorithm", "cobyla"},
    {"--starts", "3"},     {"--maxeval", "500"},     {"--max-omega", "100"},
    {"--profile", "local"}, {"--no-profile", NULL}, {"--no-stages", NULL},   {"--resample", "100"},
    {"--input-format", "csv"},   {"--signal", "ABP"},      {"--rate", "125"},
    {"--plot-format", "svg"}};
#define N_OPTS (sizeof OPTS / sizeof *OPTS)

/* The "settings" object of OUT/summary.json (malloc'd), split into the
 * settings_sha256 line (sha) and the rest (returned). */
static char *settings(const char *out, char sha[128]) {
  char p[600];
  snprintf(p, sizeof p, "%s/summary.json", out);
  char *s = pf_test_read_file(p);
  if (s == NULL) fail_msg("no %s", p);
  char *a = strstr(s, "\"settings\":"), *b = a ? strstr(a, "\"n_inputs\"") : NULL;
  assert_non_null(b);
  *b = '\0';
  char *h = strstr(a, "\"settings_sha256\":"), *e = h ? strchr(h, '\n') : NULL;
  assert_non_null(e);
  if (h == NULL || e == NULL) return NULL; /* not reached; tells GCC -O1 */
  snprintf(sha, 128, "%.*s", (int)(e - h), h);
  memmove(h, e, strlen(e) + 1);
  char *r = strdup(a);
  free(s);
  return r;
}

static void test_every_fit_option_is_hashed_and_recorded(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char in[512], out[600];
  snprintf(in, sizeof in, "%s/empty", tmp);
  assert_int_equal(mkdir(in, 0755), 0);
  snprintf(out, sizeof out, "%s/base", tmp);
  struct pf_run r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, "-q", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char sha0[128], sha[128];
  char *s0 = settings(out, sha0);
  struct pf_run hb = pf_run_cli("batch", "--help", NULL), hf = pf_run_cli("fit", "--help", NULL);
  for (size_t k = 0; k < N_OPTS; k++) {
    snprintf(out, sizeof out, "%s/o%zu", tmp, k);
    r = OPTS[k][1] ? pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, "-q",
                                OPTS[k][0], OPTS[k][1], NULL)
                   : pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, "-q",
                                OPTS[k][0], NULL);
    if (r.status != 0) fail_msg("%s: exit %d: %s", OPTS[k][0], r.status, r.err);
    pf_run_free(&r);
    char *s = settings(out, sha);
    if (strcmp(sha, sha0) == 0) fail_msg("%s does not change settings_sha256", OPTS[k][0]);
    if (strcmp(s, s0) == 0) fail_msg("%s is not recorded in summary.json's settings", OPTS[k][0]);
    free(s);
    char word[64];
    snprintf(word, sizeof word, "%s ", OPTS[k][0]);
    if (strstr(hb.out, word) == NULL) fail_msg("%s not in batch --help", OPTS[k][0]);
    if (strstr(hf.out, word) == NULL) fail_msg("%s not in fit --help", OPTS[k][0]);
  }
  pf_run_free(&hb);
  pf_run_free(&hf);
  free(s0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_fit_option_is_hashed_and_recorded)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
