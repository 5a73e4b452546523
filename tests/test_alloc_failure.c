/* test_alloc_failure.c: allocation-failure injection (issue 5). The binary
 * is linked with -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc (Makefile)
 * and GSL statically, so every allocation made by libpulsefit.a, by GSL and
 * by this file goes through the wrappers below; they fail the k-th one.
 * For k = 1 .. (allocations of a clean run) a fit, the parameter-file
 * reader, the beat reader and the fit output writers must each end with a
 * clean status (PF_ERR_NOMEM, or a failed fit with a message), never a
 * crash; LeakSanitizer (make sanitize) and memcheck (make valgrind) check
 * that no failure path leaks. NLopt is a shared library only (Debian ships
 * no libnlopt.a), so its internal allocations are not injected. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <gsl/gsl_errno.h>

#include "helpers.h"
#include "pulsefit/fit.h"
#include "report/fit_output.h"
#include "pulsefit/params.h"
#include "pulsefit/synth.h"
#include "pulsefit/waveform.h"

#define RECOVERY "fits/recovery-aorta.ini"
#define BEAT_CSV "datasets/mimic_041s01_abp_beat1.csv"
#define PWA_TXT "datasets/sphygmocor_named_pwa.txt"

/* Injection state (test-only; the fits here are single-threaded). */
static long alloc_seen;   /* allocations since inject_arm */
static long fail_at;      /* fail allocation number fail_at; 0 = never */
static int armed;         /* 1 while the code under test runs */
static long failed_count; /* allocations refused since inject_arm */

void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t size);
void *__real_realloc(void *p, size_t n);
void *__wrap_malloc(size_t n);
void *__wrap_calloc(size_t n, size_t size);
void *__wrap_realloc(void *p, size_t n);

/* 1 when this allocation is the one to fail. */
static int inject_now(void) {
  if (!armed) return 0;
  alloc_seen++;
  if (fail_at > 0 && alloc_seen == fail_at) {
    failed_count++;
    return 1;
  }
  return 0;
}

void *__wrap_malloc(size_t n) { return inject_now() ? NULL : __real_malloc(n); }
void *__wrap_calloc(size_t n, size_t size) {
  return inject_now() ? NULL : __real_calloc(n, size);
}
void *__wrap_realloc(void *p, size_t n) { return inject_now() ? NULL : __real_realloc(p, n); }

/* LeakSanitizer, this binary only: GSL 2.7's gsl_multifit_nlinear_alloc
 * (and the trust-region state it makes) returns NULL without freeing what
 * it had allocated when one of its own allocations fails. Not ours to free;
 * every other test (GSL as a shared library, nothing failing) still checks
 * that pulsefit frees its workspaces. valgrind.supp holds the same. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) { return "leak:gsl_multifit_nlinear_alloc\n"; }

/* Full allocation stacks (GSL has no frame pointers), so that the
 * suppression above sees gsl_multifit_nlinear_alloc and nothing else. */
const char *__asan_default_options(void);
const char *__asan_default_options(void) { return "fast_unwind_on_malloc=0"; }

/* Starts counting; fails allocation k (0 = none). */
static void inject_arm(long k) {
  alloc_seen = 0;
  failed_count = 0;
  fail_at = k;
  armed = 1;
}

/* Stops counting; returns the allocations seen. */
static long inject_disarm(void) {
  armed = 0;
  return alloc_seen;
}

/* At most this many k values per reader or writer; above it every
 * (n / MAX_K)-th allocation is failed (a stride), so valgrind stays fast. */
#define MAX_K 400

/* The k values to try for a clean run of n allocations: 1..n, strided. */
static long k_step(long n) { return n > MAX_K ? (n + MAX_K - 1) / MAX_K : 1; }

/* A failure is clean: PF_ERR_NOMEM with a message. */
static void assert_clean_nomem(enum pf_status st, const struct pf_error *err, long k) {
  if (st != PF_ERR_NOMEM || err->msg[0] == '\0')
    fail_msg("allocation %ld failed: status %s, message '%s'", k, pf_status_string(st),
             err->msg);
}

static struct pf_params *load_params(void) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  assert_int_equal(pf_params_read_file(RECOVERY, p, &err), PF_OK);
  return p;
}

/* A noisy synthetic beat of the recovery preset (its own truth). */
static struct pf_beat *synth_beat(const struct pf_params *p) {
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.3, 4, &b, &err), PF_OK);
  return b;
}

static void fit_options(struct pf_fit_options *o) {
  pf_fit_options_init(o);
  o->n_starts = 1;
  o->profile_u_c = 0;
}

static void test_every_failed_allocation_of_a_fit_ends_cleanly(void **state) {
  (void)state;
  struct pf_params *p = load_params();
  struct pf_beat *b = synth_beat(p);
  struct pf_fit_options o;
  fit_options(&o);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_error err;
  assert_non_null(r);
  inject_arm(0);
  enum pf_status st = pf_fit_run(p, &d, 1, &o, r, &err);
  long n = inject_disarm();
  assert_int_equal(st, PF_OK);
  assert_int_not_equal(r->status, PF_FIT_FAILED);
  assert_true(n > 0);
  long tried = 0;
  for (long k = 1; k <= n; k += k_step(n), tried++) {
    pf_error_clear(&err);
    inject_arm(k);
    st = pf_fit_run(p, &d, 1, &o, r, &err);
    inject_disarm();
    assert_int_equal(failed_count, 1);
    if (st == PF_OK && r->status == PF_FIT_FAILED && r->message[0] != '\0') continue;
    if (st == PF_OK)
      fail_msg("allocation %ld of %ld failed but the fit says %s ('%s')", k, n,
               pf_fit_status_name(r->status), r->message);
    assert_clean_nomem(st, &err, k);
  }
  print_message("fit: %ld allocations, %ld failed one at a time\n", n, tried);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static void test_every_failed_allocation_of_the_params_reader_ends_cleanly(void **state) {
  (void)state;
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  inject_arm(0);
  enum pf_status st = pf_params_read_file(RECOVERY, p, &err);
  long n = inject_disarm();
  assert_int_equal(st, PF_OK);
  long tried = 0;
  for (long k = 1; k <= n; k += k_step(n), tried++) {
    pf_error_clear(&err);
    inject_arm(k);
    st = pf_params_read_file(RECOVERY, p, &err);
    inject_disarm();
    assert_int_equal(failed_count, 1);
    assert_clean_nomem(st, &err, k);
  }
  print_message("params: %ld allocations, %ld failed one at a time\n", n, tried);
  free(p);
}

/* Fails each allocation of pf_beat_read(path) in turn. */
static void beat_reader_case(const char *path) {
  struct pf_beat *b = NULL;
  struct pf_input_report rep;
  struct pf_error err;
  inject_arm(0);
  enum pf_status st = pf_beat_read(path, NULL, &b, &rep, &err);
  long n = inject_disarm();
  assert_int_equal(st, PF_OK);
  struct pf_beat *ref = b;
  long tried = 0, recovered = 0;
  for (long k = 1; k <= n; k += k_step(n), tried++) {
    pf_error_clear(&err);
    b = NULL;
    inject_arm(k);
    st = pf_beat_read(path, NULL, &b, &rep, &err);
    inject_disarm();
    assert_int_equal(failed_count, 1);
    if (st == PF_OK) { /* libcsv retries a failed buffer growth with less */
      assert_non_null(b);
      assert_int_equal(b->n, ref->n);
      assert_memory_equal(b->p_mmhg, ref->p_mmhg, sizeof(double) * ref->n);
      pf_beat_free(b);
      recovered++;
      continue;
    }
    assert_clean_nomem(st, &err, k);
    assert_null(b);
  }
  print_message("%s: %ld allocations, %ld failed one at a time (%ld recovered by libcsv)\n",
                path, n, tried, recovered);
  pf_beat_free(ref);
}

static void test_every_failed_allocation_of_the_beat_reader_ends_cleanly(void **state) {
  (void)state;
  beat_reader_case(BEAT_CSV);
  beat_reader_case(PWA_TXT);
}

static const char *const OUT_EXT[4] = {".json", ".ini", ".residuals.csv", ".svg"};

/* Fails unless every file in dir is one of the outputs, byte-identical to
 * ref[] (no temporary or half-written file); removes them and dir. Returns
 * the number of outputs found. */
static int check_and_clear(const char *dir, char *const ref[4], long k) {
  DIR *dp = opendir(dir);
  struct dirent *e;
  int found = 0;
  char path[512];
  assert_non_null(dp);
  while ((e = readdir(dp)) != NULL) {
    if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
    int which = -1;
    for (int i = 0; i < 4; i++) {
      char name[64];
      snprintf(name, sizeof name, "fit%s", OUT_EXT[i]);
      if (strcmp(e->d_name, name) == 0) which = i;
    }
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    if (which < 0) fail_msg("allocation %ld: stray file %s", k, path);
    char *text = pf_test_read_file(path);
    assert_non_null(text);
    if (strcmp(text, ref[which]) != 0) fail_msg("allocation %ld: %s differs", k, path);
    free(text);
    remove(path);
    found++;
  }
  closedir(dp);
  assert_int_equal(rmdir(dir), 0);
  return found;
}

static void test_every_failed_allocation_of_the_fit_writers_leaves_no_partial_file(void **state) {
  (void)state;
  struct pf_params *p = load_params();
  struct pf_beat *b = synth_beat(p);
  struct pf_fit_options o;
  fit_options(&o);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_error err;
  assert_non_null(r);
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  struct pf_fit_run_info info = {"test", RECOVERY, "", &o, 1, {{0}}, 0, {{0}}};
  info.input[0] = (struct pf_fit_input){"synthetic.csv", "", 0, b, NULL};
  const char *dir = pf_test_temp_dir();
  assert_non_null(dir);
  inject_arm(0);
  enum pf_status st = pf_fit_write_all(dir, "fit", PF_PLOT_SVG, r, &info, &err);
  long n = inject_disarm();
  assert_int_equal(st, PF_OK);
  char *ref[4];
  for (int i = 0; i < 4; i++) {
    char path[512];
    snprintf(path, sizeof path, "%s/fit%s", dir, OUT_EXT[i]);
    assert_non_null(ref[i] = pf_test_read_file(path));
    remove(path);
  }
  assert_int_equal(rmdir(dir), 0);
  long tried = 0;
  for (long k = 1; k <= n; k += k_step(n), tried++) {
    assert_non_null(dir = pf_test_temp_dir());
    pf_error_clear(&err);
    inject_arm(k);
    st = pf_fit_write_all(dir, "fit", PF_PLOT_SVG, r, &info, &err);
    inject_disarm();
    assert_int_equal(failed_count, 1);
    int found = check_and_clear(dir, ref, k);
    if (st == PF_OK) assert_int_equal(found, 4);
    else assert_clean_nomem(st, &err, k);
  }
  print_message("writers: %ld allocations, %ld failed one at a time\n", n, tried);
  for (int i = 0; i < 4; i++) free(ref[i]);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

int main(void) {
  gsl_set_error_handler_off();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_failed_allocation_of_the_params_reader_ends_cleanly),
      cmocka_unit_test(test_every_failed_allocation_of_the_beat_reader_ends_cleanly),
      cmocka_unit_test(test_every_failed_allocation_of_a_fit_ends_cleanly),
      cmocka_unit_test(test_every_failed_allocation_of_the_fit_writers_leaves_no_partial_file),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
