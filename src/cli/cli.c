/* cli.c: shared CLI helpers: diagnostics, option parsing over getopt_long
 * from each command's option table, help text and quantity parsing. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"
#include "pulsefit/params.h"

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
  fprintf(f, "  %-28s %s\n", "    --version", "show the version and exit");
}

#define MAX_OPTS 48
#define ID_HELP 'h'
#define ID_VERSION 1 /* getopt value of --version (no short letter) */

/* Problems of cmd's table, printed on f; returns how many. */
static int check_table(const struct cli_command *cmd, FILE *f) {
  int bad = 0, n = 0;
  for (const struct cli_opt *o = cmd->opts; o->name != NULL; o++, n++) {
    if (o->id <= 0) bad++, fprintf(f, "%s: --%s has id %d (must be > 0)\n", cmd->name, o->name, o->id);
    if (o->short_name == 'h' || strcmp(o->name, "help") == 0 || strcmp(o->name, "version") == 0)
      bad++, fprintf(f, "%s: --%s takes a built-in name or letter\n", cmd->name, o->name);
    for (const struct cli_opt *p = cmd->opts; p != o; p++) {
      if (p->id == o->id) bad++, fprintf(f, "%s: --%s and --%s share id %d\n", cmd->name, p->name, o->name, o->id);
      if (strcmp(p->name, o->name) == 0) bad++, fprintf(f, "%s: --%s is listed twice\n", cmd->name, o->name);
      if (o->short_name && p->short_name == o->short_name)
        bad++, fprintf(f, "%s: -%c is listed twice\n", cmd->name, o->short_name);
    }
  }
  if (n > MAX_OPTS) bad++, fprintf(f, "%s: %d options, at most %d\n", cmd->name, n, MAX_OPTS);
  if (cmd->handle == NULL) bad++, fprintf(f, "%s: no option handler\n", cmd->name);
  return bad;
}

int cli_check_commands(FILE *f) {
  int bad = 0;
  void *user = calloc(1, 1 << 20); /* zeroed room for any command's options */
  if (user == NULL) return 1;
  for (int i = 0; cli_commands[i] != NULL; i++) {
    const struct cli_command *c = cli_commands[i];
    bad += check_table(c, f);
    /* An id no option has: the handler must refuse it, never give it
     * another option's meaning. */
    if (c->handle != NULL && c->handle(user, 0x7fff0000, "1") != CLI_OPT_UNHANDLED)
      bad++, fprintf(f, "%s: the handler accepts an id of no option\n", c->name);
  }
  free(user);
  return bad;
}

/* The element of argv that holds the short option letter c: the one getopt
 * is in (argv[optind]) or has just left (argv[optind - 1]). */
static const char *short_origin(int argc, char **argv, int c) {
  for (int k = optind; k >= optind - 1 && k >= 1; k--)
    if (k < argc && argv[k][0] == '-' && argv[k][1] != '-' && strchr(argv[k] + 1, c))
      return argv[k];
  return NULL;
}

/* The usage error of a bad option: names the option itself (-b of
 * -beat.csv, --nope of --nope=1) and hints at './' for a file name that
 * starts with '-'. */
static int bad_option(const struct cli_command *cmd, int argc, char **argv, int missing) {
  if (optopt > 0 && optopt < 256 && optopt != ID_VERSION) {
    const char *in = short_origin(argc, argv, optopt);
    if (missing) return cli_usage_error(cmd, "option '-%c' needs an argument", optopt);
    if (in != NULL && strlen(in) > 2)
      return cli_usage_error(cmd, "unknown option '-%c' in '%s' (a file name that starts "
                             "with '-' is written ./%s, or after --)", optopt, in, in);
    return cli_usage_error(cmd, "unknown option '-%c'", optopt);
  }
  const char *arg = optind >= 1 && optind <= argc ? argv[optind - 1] : "?";
  char name[128];
  size_t len = strcspn(arg, "=");
  snprintf(name, sizeof name, "%.*s", (int)(len < 100 ? len : 100), arg);
  if (missing) return cli_usage_error(cmd, "option '%s' needs an argument", name);
  if (optopt >= 256 || optopt == ID_VERSION)
    return cli_usage_error(cmd, "option '%s' takes no argument", name);
  return cli_usage_error(cmd, "unknown option '%s'", name);
}

int cli_parse(const struct cli_command *cmd, int argc, char **argv, void *user,
              int *first_arg) {
  struct option lo[MAX_OPTS + 3];
  char shorts[3 * MAX_OPTS + 4] = ":h";
  if (check_table(cmd, stderr) != 0) {
    cli_error("internal error: the option table of '%s' is malformed", cmd->name);
    return CLI_EXIT_RUNTIME;
  }
  int n = 0;
  for (const struct cli_opt *o = cmd->opts; o->name != NULL; o++, n++) {
    lo[n] = (struct option){o->name, o->arg ? required_argument : no_argument, NULL, 256 + n};
    if (o->short_name) {
      size_t len = strlen(shorts);
      shorts[len] = (char)o->short_name;
      shorts[len + 1] = o->arg ? ':' : '\0';
      shorts[len + 2] = '\0';
    }
  }
  lo[n++] = (struct option){"help", no_argument, NULL, ID_HELP};
  lo[n++] = (struct option){"version", no_argument, NULL, ID_VERSION};
  lo[n] = (struct option){NULL, 0, NULL, 0};
  optind = 1;
  opterr = 0;
  int c, version = 0;
  while ((c = getopt_long(argc, argv, shorts, lo, NULL)) != -1) {
    if (c == ID_HELP) {
      cli_print_help(cmd, stdout);
      return CLI_EXIT_OK;
    }
    if (c == ID_VERSION) {
      version = 1;
      continue;
    }
    if (c == '?' || c == ':') return bad_option(cmd, argc, argv, c == ':');
    const struct cli_opt *o = NULL;
    if (c >= 256) {
      o = &cmd->opts[c - 256];
    } else {
      for (const struct cli_opt *p = cmd->opts; p->name != NULL; p++)
        if (p->short_name == c) o = p;
    }
    if (o == NULL) return bad_option(cmd, argc, argv, 0);
    int r = cmd->handle(user, o->id, optarg);
    if (r == CLI_OPT_UNHANDLED) {
      cli_error("internal error: option --%s of '%s' has no handler", o->name, cmd->name);
      return CLI_EXIT_RUNTIME;
    }
    if (r != 0) return r;
  }
  if (version) {
    if (optind < argc)
      return cli_usage_error(cmd, "--version takes no other argument, got '%s'", argv[optind]);
    printf("pulsefit %s\n", PF_VERSION);
    return CLI_EXIT_OK;
  }
  *first_arg = optind;
  return -1;
}

/* 1 when path names an existing folder. */
static int is_folder(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* All of standard input, NUL-terminated (malloc'd), or NULL. */
static char *slurp_stdin(void) {
  size_t n = 0, cap = 1 << 16;
  char *buf = malloc(cap);
  while (buf != NULL) {
    if (n + 1 >= cap) {
      char *b = cap < ((size_t)1 << 30) ? realloc(buf, cap * 2) : NULL;
      if (b == NULL) break;
      buf = b;
      cap *= 2;
    }
    size_t got = fread(buf + n, 1, cap - 1 - n, stdin);
    n += got;
    if (got == 0) {
      if (ferror(stdin)) break;
      buf[n] = '\0';
      return buf;
    }
  }
  free(buf);
  return NULL;
}

int cli_read_params(const char *path, struct pf_params *p) {
  struct pf_error err = {0};
  enum pf_status st;
  if (strcmp(path, "-") == 0) {
    char *text = slurp_stdin();
    if (text == NULL) {
      cli_error("-: cannot read the parameter file from standard input");
      return CLI_EXIT_RUNTIME;
    }
    st = pf_params_read_string(text, "-", p, &err);
    free(text);
    return st == PF_OK ? 0 : cli_fail(st, &err);
  }
  st = pf_params_read_file(path, p, &err);
  if (st == PF_OK) return 0;
  return cli_fail(st, &err);
}

int cli_check_recording(const char *path) {
  if (!is_folder(path)) return 0;
  cli_error("%s: is a folder, not a recording (to fit every recording in it: pulsefit batch "
            "%s --params P.ini -o OUTDIR)", path, path);
  return CLI_EXIT_INPUT;
}

int cli_stdin_file(char *path, size_t size) {
  const char *tmp = getenv("TMPDIR");
  char dir[4096];
  snprintf(dir, sizeof dir, "%s/pulsefit-XXXXXX", tmp && tmp[0] ? tmp : "/tmp");
  if (mkdtemp(dir) == NULL || (size_t)snprintf(path, size, "%s/stdin", dir) >= size) {
    cli_error("cannot make a temporary copy of standard input: %s", strerror(errno));
    return CLI_EXIT_RUNTIME;
  }
  FILE *f = fopen(path, "wb");
  char buf[65536];
  size_t n;
  int bad = f == NULL;
  while (!bad && (n = fread(buf, 1, sizeof buf, stdin)) > 0) bad = fwrite(buf, 1, n, f) != n;
  bad |= ferror(stdin) != 0;
  if (f != NULL) bad |= fclose(f) != 0;
  if (bad) {
    cli_error("-: cannot copy standard input to %s", path);
    cli_stdin_release(path);
    return CLI_EXIT_RUNTIME;
  }
  return 0;
}

void cli_stdin_release(const char *path) {
  char dir[4096];
  snprintf(dir, sizeof dir, "%s", path);
  char *slash = strrchr(dir, '/');
  unlink(path);
  if (slash != NULL) {
    *slash = '\0';
    rmdir(dir);
  }
}

int cli_input_format(const struct cli_command *cmd, const char *arg,
                     enum pf_input_format *out) {
  if (strcmp(arg, "sphygmocor") == 0) {
    cli_warn("'pulsefit %s': the input format 'sphygmocor' is now 'sphygmocor-pwa' (the old "
             "name goes in the next version)", cmd->name);
    arg = "sphygmocor-pwa";
  }
  if (pf_input_format_parse(arg, out) != 0)
    return cli_usage_error(cmd, "--input-format is one of %s, not '%s'", CLI_INPUT_FORMATS, arg);
  return 0;
}

void cli_warn_renamed(const struct cli_command *cmd, const char *old, const char *now) {
  cli_warn("'pulsefit %s': %s is now %s (the old name goes in the next version)", cmd->name, old,
           now);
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

int cli_parse_record_time(const char *text, double *out) {
  if (strchr(text, ':') == NULL)
    return cli_parse_quantity(text, PF_DIM_TIME, "s", out) != 0 || !(*out >= 0) ? -1 : 0;
  double t = 0;
  int fields = 0;
  const char *s = text;
  for (;;) {
    char *end = NULL;
    if (!(*s >= '0' && *s <= '9')) return -1;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || errno == ERANGE || !isfinite(v) || v < 0) return -1;
    fields++;
    if (*end == ':') {
      if (v != floor(v) || fields >= 3 || (fields > 1 && v >= 60)) return -1;
      t = 60 * (t + v);
      s = end + 1;
      continue;
    }
    if (*end != '\0' || v >= 60) return -1; /* seconds after a colon: below 60 */
    t += v;
    break;
  }
  *out = t;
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
