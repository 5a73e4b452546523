/* helpers.h: what the cmocka tests share: a relative-tolerance assertion
 * (cmocka 1.1.5 has no assert_double_equal), paths to the shared data and
 * the built CLI, and running the CLI with its output captured. */
#ifndef PULSEFIT_TEST_HELPERS_H
#define PULSEFIT_TEST_HELPERS_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

/* Fails unless |got - want| <= rtol * max(|want|, tiny). */
#define assert_close(got, want, rtol) \
  pf_test_assert_close((got), (want), (rtol), #got, __FILE__, __LINE__)
void pf_test_assert_close(double got, double want, double rtol, const char *expr,
                          const char *file, int line);

/* Fails unless |got - want| <= atol. */
#define assert_near(got, want, atol) \
  pf_test_assert_near((got), (want), (atol), #got, __FILE__, __LINE__)
void pf_test_assert_near(double got, double want, double atol, const char *expr,
                         const char *file, int line);

/* Result of running the CLI. */
struct pf_run {
  int status;      /* exit status, or -1 when it did not exit normally */
  char *out;       /* captured stdout, NUL-terminated (free with pf_run_free) */
  char *err;       /* captured stderr */
};

/* Runs "$PULSEFIT args..." (args NULL-terminated) with stdout and stderr
 * captured. PULSEFIT defaults to build/pulsefit. */
struct pf_run pf_run_cli(const char *arg0, ...);
void pf_run_free(struct pf_run *r);

/* Path of the project root (the tests run from it) and of ../shared. */
const char *pf_test_shared_dir(void);

/* Writes text to a new temporary file with the given suffix; returns its
 * path (static storage per call slot, up to 16 slots in rotation). */
const char *pf_test_write_temp(const char *text, const char *suffix);

/* Reads a whole file into a malloc'd NUL-terminated string, or NULL. */
char *pf_test_read_file(const char *path);

/* 1 when the file exists. */
int pf_test_exists(const char *path);

/* A fresh empty temporary directory (static storage, rotating slots). */
const char *pf_test_temp_dir(void);

/* The build directory of the binary under test: the folder of $PULSEFIT
 * (default build/pulsefit, so "build"; "." for a bare name). */
void pf_test_build_dir(char *buf, size_t size);

/* Runs the shell command cmd with stdout and stderr in *out (malloc'd, may
 * be NULL); returns system()'s status. */
int pf_test_sh(const char *cmd, char **out);

/* Writes a synthetic aortic beat (pulsefit synth fits/aorta.ini) to path;
 * fails the test when it cannot. */
void pf_test_synth(const char *path);

/* The input folder of a batch test: tmp/name into in (size bytes), made;
 * with file non-NULL, a synthetic beat (pf_test_synth) tmp/name/file in
 * it. */
void pf_test_study_dir(const char *tmp, const char *name, const char *file, char *in,
                       size_t size);

/* A parameter file read into a new pf_params (free it); fails the test,
 * with the reader's message, when it cannot. */
struct pf_params;
struct pf_params *pf_test_load_params(const char *path);

#endif
