/* test_tutorial.c: runs every command of docs/tutorial.md (the "$ " lines
 * of its console blocks, from the top of the checkout, in order) and
 * checks that each exits 0 and prints the first output line the page
 * shows, so the tutorial cannot go stale. `make ...` lines are skipped:
 * make test has just built everything, and running make inside make test
 * would recurse. Regenerate the page with scripts/make-tutorial.sh. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "helpers.h"

#define MAX_CMDS 64

/* One command of the page and the first line it showed (may be ""). */
struct cmd {
  char text[1024];   /* the command */
  char first[512];   /* its first output line on the page */
};

static int parse(const char *page, struct cmd *c) {
  int n = 0, inblock = 0;
  const char *line = page;
  while (line && *line && n < MAX_CMDS) {
    const char *nl = strchr(line, '\n');
    size_t len = nl ? (size_t)(nl - line) : strlen(line);
    if (len >= 10 && strncmp(line, "```console", 10) == 0) inblock = 1;
    else if (len == 3 && strncmp(line, "```", 3) == 0) inblock = 0;
    else if (inblock && len > 2 && strncmp(line, "$ ", 2) == 0) {
      snprintf(c[n].text, sizeof c[n].text, "%.*s", (int)(len - 2), line + 2);
      c[n].first[0] = '\0';
      const char *next = nl ? nl + 1 : NULL;
      if (next && strncmp(next, "$ ", 2) != 0 && strncmp(next, "```", 3) != 0) {
        const char *e = strchr(next, '\n');
        snprintf(c[n].first, sizeof c[n].first, "%.*s", (int)(e ? e - next : (long)strlen(next)),
                 next);
      }
      n++;
    }
    line = nl ? nl + 1 : NULL;
  }
  return n;
}

/* Writes command text to f with every "build/pulsefit" replaced by bin
 * (the binary under test, which may live in another build directory). */
static void write_command(FILE *f, const char *text, const char *bin) {
  const char *at = text, *hit;
  while (bin && (hit = strstr(at, "build/pulsefit")) != NULL) {
    fprintf(f, "%.*s%s", (int)(hit - at), at, bin);
    at = hit + strlen("build/pulsefit");
  }
  fprintf(f, "%s\n", at);
}

static void test_every_tutorial_command_still_works(void **state) {
  (void)state;
  char *page = pf_test_read_file("docs/tutorial.md");
  assert_non_null(page);
  static struct cmd c[MAX_CMDS];
  int n = parse(page, c), run = 0;
  assert_true(n >= 8);
  assert_int_equal(system("rm -rf tutorial"), 0);
  const char *bin = getenv("PULSEFIT");
  char script[64], outp[64], sh[192];
  snprintf(script, sizeof script, "/tmp/pf_tutorial_%ld.sh", (long)getpid());
  snprintf(outp, sizeof outp, "/tmp/pf_tutorial_%ld.out", (long)getpid());
  snprintf(sh, sizeof sh, "bash %s >%s 2>&1 </dev/null", script, outp);
  for (int i = 0; i < n; i++) {
    if (strncmp(c[i].text, "make", 4) == 0) continue;
    FILE *f = fopen(script, "w");
    assert_non_null(f);
    write_command(f, c[i].text, bin);
    fclose(f);
    int st = system(sh);
    char *out = pf_test_read_file(outp);
    if (st != 0) fail_msg("tutorial command failed (%d): %s\n%s", st, c[i].text, out);
    if (c[i].first[0] != '\0' && strncmp(out, c[i].first, strlen(c[i].first)) != 0)
      fail_msg("tutorial command '%s' now prints\n%s\ninstead of\n%s", c[i].text, out, c[i].first);
    free(out);
    run++;
  }
  assert_true(run >= 8);
  remove(script);
  remove(outp);
  assert_int_equal(system("rm -rf tutorial"), 0);
  free(page);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_tutorial_command_still_works),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
