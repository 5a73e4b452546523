/* test_batch_rows.c: the columns a batch row gets from a fit result
 * (src/batch/rows.c): the named profiles of --profile NAME carry their
 * 95% set and verdict into summary.csv, as u_c's do. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "batch/rows.h"
#include "pulsefit/fit.h"

static void test_named_profiles_are_columns(void **state) {
  (void)state;
  struct pf_fit_result *res = pf_fit_result_alloc();
  assert_non_null(res);
  res->status = PF_FIT_OK;
  res->n_profiled = 2;
  struct pf_fit_param_profile *g = &res->profiled[0];
  strcpy(g->qname, "F.c");
  g->n_sets = 2;
  g->set[0][0] = 0.001;
  g->set[0][1] = 0.002;
  g->set[1][0] = 0.004;
  g->set[1][1] = 0.005;
  g->ident = PF_UC_MULTIMODAL;
  g = &res->profiled[1];
  strcpy(g->qname, "aorta.P_ref");
  g->n_sets = 1;
  g->set[0][0] = 10541;
  g->set[0][1] = 10713;
  g->ident = PF_UC_IDENTIFIED;
  struct batch_outcome o = {0};
  o.id = "p1";
  o.files = "p1.csv";
  o.velocity_files = "";
  o.status = "ok";
  o.message = "";
  o.res = res;
  o.inputs_sha256 = o.params_sha256 = o.settings_sha256 = "";
  struct batch_row row = {0};
  assert_int_equal(pf_batch_row_from_outcome(&row, &o), PF_OK);
  assert_string_equal(pf_batch_row_get(&row, "F.c.ci95_set"), "0.001..0.002 | 0.004..0.005");
  assert_string_equal(pf_batch_row_get(&row, "F.c.identifiability"), "multimodal");
  assert_string_equal(pf_batch_row_get(&row, "aorta.P_ref.ci95_set"), "10541..10713");
  assert_string_equal(pf_batch_row_get(&row, "aorta.P_ref.identifiability"), "identified");
  pf_batch_row_clear(&row);
  res->n_profiled = 0; /* without --profile NAME: no such columns */
  assert_int_equal(pf_batch_row_from_outcome(&row, &o), PF_OK);
  assert_null(pf_batch_row_get(&row, "F.c.ci95_set"));
  pf_batch_row_clear(&row);
  pf_fit_result_free(res);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_named_profiles_are_columns)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
