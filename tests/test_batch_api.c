/* test_batch_api.c: the batch as a library (include/pulsefit/batch.h),
 * without the CLI: a folder of two synthetic beats and one corrupt file
 * fitted through the handle gives a progress call per input, counts that
 * agree with summary.csv, and a resume that fits nothing; a stop flag set
 * before the run takes no input and says "interrupted"; an output folder
 * that is the input folder is refused. */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "helpers.h"
#include "pulsefit/batch.h"

/* Counts of the progress callback. */
struct seen {
  int calls, ok, failed, up_to_date;
  int reasons;  /* failed calls that gave a reason */
};

static void on_progress(void *user, const struct pf_batch_progress *p) {
  struct seen *s = user;
  s->calls++;
  s->ok += p->outcome == PF_BATCH_OK;
  s->failed += p->outcome == PF_BATCH_FAILED;
  s->up_to_date += p->outcome == PF_BATCH_UP_TO_DATE;
  s->reasons += p->outcome == PF_BATCH_FAILED && p->reason[0] != '\0';
  assert_true(p->done <= p->total);
}

/* dir with g0.csv, g1.csv (synth beats) and bad.csv. */
static void fill(const char *dir) {
  char path[1024];
  for (int i = 0; i < 2; i++) {
    snprintf(path, sizeof path, "%s/g%d.csv", dir, i);
    struct pf_run r = pf_run_cli("synth", "fits/aorta.ini", "-o", path, NULL);
    assert_int_equal(r.status, 0);
    pf_run_free(&r);
  }
  snprintf(path, sizeof path, "%s/bad.csv", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs("t_s,p_mmHg\n0,80\nfoo,bar\n", f);
  fclose(f);
}

static void options(struct pf_batch_options *o, const char *out) {
  pf_batch_options_init(o);
  o->params_path = "fits/aorta.ini";
  o->outdir = out;
  o->jobs = 2;
  o->fit.n_starts = 2;
  o->fit.profile_u_c = 0;
  o->fit.maxeval = 3000;
  o->tool_version = "test";
}

static void test_batch_api_run_resume_stop(void **state) {
  (void)state;
  char in[512], out[512], out2[512];
  snprintf(in, sizeof in, "%s/in", pf_test_temp_dir());
  snprintf(out, sizeof out, "%s/out", pf_test_temp_dir());
  snprintf(out2, sizeof out2, "%s/out2", pf_test_temp_dir());
  assert_int_equal(mkdir(in, 0755), 0);
  fill(in);
  struct pf_batch_options o;
  options(&o, out);
  struct pf_error err = {0};
  for (int pass = 0; pass < 2; pass++) {
    o.resume = pass;
    struct pf_batch *b = NULL;
    assert_int_equal(pf_batch_create(&o, &b, &err), PF_OK);
    assert_int_equal(pf_batch_add_folder(b, in, &err), PF_OK);
    struct seen s = {0};
    assert_int_equal(pf_batch_run(b, on_progress, &s, NULL, &err), PF_OK);
    struct pf_batch_counts c;
    pf_batch_get_counts(b, &c);
    pf_batch_free(b);
    assert_int_equal(c.n_inputs, 3);
    assert_int_equal(c.done, 3);
    assert_int_equal(c.failed, 1);
    assert_int_equal(c.interrupted, 0);
    assert_int_equal(s.calls, 3);
    assert_int_equal(c.up_to_date, pass ? 3 : 0);
    assert_int_equal(s.up_to_date, pass ? 3 : 0);
    if (pass == 0) {
      assert_int_equal(s.ok, 2);
      assert_int_equal(s.failed, 1);
      assert_int_equal(s.reasons, 1);
    }
  }
  char path[600];
  snprintf(path, sizeof path, "%s/summary.csv", out);
  char *sum = pf_test_read_file(path);
  assert_non_null(sum);
  assert_non_null(strstr(sum, "\ng0,"));
  assert_non_null(strstr(sum, "\nbad,"));
  free(sum);

  /* A stop flag already set: nothing fitted, the summary says interrupted. */
  volatile sig_atomic_t stop = 1;
  options(&o, out2);
  struct pf_batch *b = NULL;
  assert_int_equal(pf_batch_create(&o, &b, &err), PF_OK);
  assert_int_equal(pf_batch_add_folder(b, in, &err), PF_OK);
  struct seen s = {0};
  assert_int_equal(pf_batch_run(b, on_progress, &s, &stop, &err), PF_OK);
  struct pf_batch_counts c;
  pf_batch_get_counts(b, &c);
  pf_batch_free(b);
  assert_int_equal(s.calls, 0);
  assert_int_equal(c.not_run, 3);
  assert_int_equal(c.interrupted, 1);
  snprintf(path, sizeof path, "%s/summary.json", out2);
  char *js = pf_test_read_file(path);
  assert_non_null(js);
  assert_non_null(strstr(js, "\"interrupted\":\ttrue"));
  free(js);

  /* The output folder is the input folder. */
  options(&o, in);
  assert_int_equal(pf_batch_create(&o, &b, &err), PF_OK);
  assert_int_equal(pf_batch_add_folder(b, in, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "output directory is the input directory"));
  pf_batch_free(b);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_batch_api_run_resume_stop)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
