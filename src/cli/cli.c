/* cli.c: shared CLI helpers: diagnostics, option parsing over getopt_long
 * from each command's option table, help text and quantity parsing. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

static void vsay(const char *level, const char *fmt, va_list ap) {
  fprintf(stderr, "pulsefit: %s: ", level);
  vfprintf(stderr, fmt, ap);
  fputc('\n', stderr);
}

void cli_error(const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vsay("error", fmt, ap);
  va_end(ap);
}

void cli_warn(const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vsay("warning", fmt, ap);
  va_end(ap);
}

int cli_usage_error(const struct cli_command *cmd, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vsay("error", fmt, ap);
  va_end(ap);
  if (cmd != NULL)
    fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmd->name);
  else
    fprintf(stderr, "Try 'pulsefit --help'.\n");
  return CLI_EXIT_USAGE;
}

int cli_fail(enum pf_status st, const struct pf_error *err) {
  char buf[2 * PF_ERROR_TEXT_MAX];
  if (err != NULL && err->msg[0] != '\0')
    cli_error("%s", pf_error_format(err, buf, sizeof buf));
  else
    cli_error("%s", pf_status_string(st));
  switch (st) {
    case PF_OK: return CLI_EXIT_OK;
    case PF_ERR_IO:
    case PF_ERR_PARSE:
    case PF_ERR_INVALID:
    case PF_ERR_DOMAIN: return CLI_EXIT_INPUT;
    case PF_ERR_NOCONV: return CLI_EXIT_NOCONV;
    case PF_ERR_NOMEM:
    case PF_ERR_INTERNAL: return CLI_EXIT_RUNTIME;
  }
  return CLI_EXIT_RUNTIME;
}

void cli_print_help(const struct cli_command *cmd, FILE *f) {
  fprintf(f, "Usage: pulsefit %s %s\n\n%s\n\nOptions:\n", cmd->name, cmd->usage,
          cmd->description);
  for (const struct cli_opt *o = cmd->opts; o->name != NULL; o++) {
    char left[64];
    if (o->short_name)
      snprintf(left, sizeof left, "-%c, --%s%s%s", o->short_name, o->name,
               o->arg ? " " : "", o->arg ? o->arg : "");
    else
      snprintf(left, sizeof left, "    --%s%s%s", o->name, o->arg ? " " : "",
               o->arg ? o->arg : "");
    fprintf(f, "  %-28s %s\n", left, o->help);
  }
  fprintf(f, "  %-28s %s\n", "-h, --help", "show this help and exit");
}

#define MAX_OPTS 48

int cli_parse(const struct cli_command *cmd, int argc, char **argv,
              int (*handle)(void *user, const char *name, const char *arg),
              void *user, int *first_arg) {
  struct option lo[MAX_OPTS + 2];
  char shorts[3 * MAX_OPTS + 4] = ":h";
  int n = 0;
  for (const struct cli_opt *o = cmd->opts; o->name != NULL && n < MAX_OPTS; o++, n++) {
    lo[n] = (struct option){o->name, o->arg ? required_argument : no_argument,
                            NULL, 256 + n};
    if (o->short_name) {
      size_t len = strlen(shorts);
      shorts[len] = (char)o->short_name;
      shorts[len + 1] = o->arg ? ':' : '\0';
      shorts[len + 2] = '\0';
    }
  }
  lo[n++] = (struct option){"help", no_argument, NULL, 'h'};
  lo[n] = (struct option){NULL, 0, NULL, 0};
  optind = 1;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, shorts, lo, NULL)) != -1) {
    if (c == 'h') {
      cli_print_help(cmd, stdout);
      return CLI_EXIT_OK;
    }
    if (c == '?')
      return cli_usage_error(cmd, "unknown option '%s'", argv[optind - 1]);
    if (c == ':')
      return cli_usage_error(cmd, "option '%s' needs an argument", argv[optind - 1]);
    const struct cli_opt *o = NULL;
    if (c >= 256) {
      o = &cmd->opts[c - 256];
    } else {
      for (const struct cli_opt *p = cmd->opts; p->name != NULL; p++)
        if (p->short_name == c) o = p;
    }
    if (o == NULL) return cli_usage_error(cmd, "unknown option");
    int r = handle(user, o->name, optarg);
    if (r != 0) return r;
  }
  *first_arg = optind;
  return -1;
}

int cli_parse_quantity(const char *text, enum pf_dim dim,
                       const char *default_unit, double *out) {
  char *end = NULL;
  errno = 0;
  double v = strtod(text, &end);
  if (end == text || errno == ERANGE || !isfinite(v)) return -1;
  while (*end == ' ') end++;
  const char *unit = *end != '\0' ? end : default_unit;
  if (unit[0] == '\0') {
    *out = v;
    return 0;
  }
  const struct pf_unit *u = pf_unit_find(unit);
  if (u == NULL || u->dim != dim) return -1;
  *out = v * u->to_si;
  return 0;
}

int cli_parse_count(const char *text, long *out) {
  char *end = NULL;
  errno = 0;
  long v = strtol(text, &end, 10);
  if (end == text || *end != '\0' || errno == ERANGE || v < 0) return -1;
  *out = v;
  return 0;
}
