/* helpers.c: shared test helpers (tests/helpers.h). */
#define _DEFAULT_SOURCE
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "helpers.h"
#include "pulsefit/params.h"

void pf_test_assert_close(double got, double want, double rtol, const char *expr,
                          const char *file, int line) {
  double scale = fmax(fabs(want), 1e-300);
  if (!(fabs(got - want) <= rtol * scale)) {
    print_error("%s = %.17g, want %.17g (rtol %g, rel err %.3g)\n", expr, got,
                want, rtol, fabs(got - want) / scale);
    _fail(file, line);
  }
}

void pf_test_assert_near(double got, double want, double atol, const char *expr,
                         const char *file, int line) {
  if (!(fabs(got - want) <= atol)) {
    print_error("%s = %.17g, want %.17g (atol %g)\n", expr, got, want, atol);
    _fail(file, line);
  }
}

char *pf_test_read_file(const char *path) {
  FILE *f = fopen(path, "rb");
  if (f == NULL) return NULL;
  size_t cap = 4096, n = 0;
  char *buf = malloc(cap);
  size_t got;
  while (buf && (got = fread(buf + n, 1, cap - n - 1, f)) > 0) {
    n += got;
    if (cap - n - 1 == 0) {
      char *nb = realloc(buf, cap *= 2);
      if (nb == NULL) { free(buf); buf = NULL; }
      else buf = nb;
    }
  }
  fclose(f);
  if (buf) buf[n] = '\0';
  return buf;
}

struct pf_run pf_run_cli(const char *arg0, ...) {
  struct pf_run r = {-1, NULL, NULL};
  const char *argv[64];
  int n = 0;
  const char *bin = getenv("PULSEFIT");
  argv[n++] = bin ? bin : "build/pulsefit";
  va_list ap;
  va_start(ap, arg0);
  for (const char *a = arg0; a != NULL && n < 63; a = va_arg(ap, const char *))
    argv[n++] = a;
  va_end(ap);
  argv[n] = NULL;
  char out_path[] = "/tmp/pf_test_outXXXXXX", err_path[] = "/tmp/pf_test_errXXXXXX";
  int fo = mkstemp(out_path), fe = mkstemp(err_path);
  if (fo < 0 || fe < 0) return r;
  fflush(NULL);
  pid_t pid = fork();
  if (pid == 0) {
    dup2(fo, 1);
    dup2(fe, 2);
    int fd0 = open("/dev/null", 0);
    if (fd0 >= 0) dup2(fd0, 0);
    execv(argv[0], (char *const *)argv);
    _exit(127);
  }
  int status = 0;
  if (pid > 0) waitpid(pid, &status, 0);
  close(fo);
  close(fe);
  r.status = pid > 0 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = pf_test_read_file(out_path);
  r.err = pf_test_read_file(err_path);
  unlink(out_path);
  unlink(err_path);
  return r;
}

void pf_run_free(struct pf_run *r) {
  free(r->out);
  free(r->err);
  r->out = r->err = NULL;
}

const char *pf_test_shared_dir(void) {
  const char *s = getenv("PULSEFIT_SHARED");
  return s ? s : "../shared";
}

const char *pf_test_write_temp(const char *text, const char *suffix) {
  static char paths[16][64];
  static int slot;
  char *p = paths[slot++ % 16];
  snprintf(p, 64, "/tmp/pf_test_XXXXXX%s", suffix);
  int fd = mkstemps(p, (int)strlen(suffix));
  if (fd < 0) return NULL;
  size_t len = strlen(text);
  if (write(fd, text, len) != (ssize_t)len) { close(fd); return NULL; }
  close(fd);
  return p;
}

int pf_test_exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

const char *pf_test_temp_dir(void) {
  static char dirs[8][64];
  static int slot;
  char *d = dirs[slot++ % 8];
  snprintf(d, 64, "/tmp/pf_test_dirXXXXXX");
  return mkdtemp(d);
}

void pf_test_build_dir(char *buf, size_t size) {
  const char *bin = getenv("PULSEFIT");
  snprintf(buf, size, "%s", bin ? bin : "build/pulsefit");
  char *slash = strrchr(buf, '/');
  if (slash) *slash = '\0';
  else snprintf(buf, size, ".");
}

int pf_test_sh(const char *cmd, char **out) {
  const char *dir = pf_test_temp_dir();
  char full[8192], log[1024];
  snprintf(log, sizeof log, "%s/log", dir);
  snprintf(full, sizeof full, "%s >%s 2>&1", cmd, log);
  int rc = system(full);
  *out = pf_test_read_file(log);
  return rc;
}

void pf_test_synth(const char *path) {
  struct pf_run r = pf_run_cli("synth", "fits/aorta.ini", "-o", path, NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
}

void pf_test_study_dir(const char *tmp, const char *name, const char *file, char *in,
                       size_t size) {
  snprintf(in, size, "%s/%s", tmp, name);
  assert_int_equal(mkdir(in, 0755), 0);
  if (file == NULL) return;
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", in, file);
  pf_test_synth(path);
}

struct pf_params *pf_test_load_params(const char *path) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  if (pf_params_read_file(path, p, &err) != PF_OK) print_error("%s\n", err.msg);
  assert_int_equal(pf_params_read_file(path, p, &err), PF_OK);
  return p;
}
