/* cli.h: what the pulsefit subcommands share: exit codes, one-line
 * diagnostics on stderr, option tables (one per command, used by getopt_long,
 * --help and the man page) and quantity parsing with units. */
#ifndef PULSEFIT_CLI_H
#define PULSEFIT_CLI_H

#include <getopt.h>
#include <stdio.h>

#include "pulsefit/status.h"
#include "pulsefit/units.h"

#define PF_VERSION "0.1.0"

/* Documented exit codes (docs/cli.md). */
enum cli_exit {
  CLI_EXIT_OK = 0,        /* success */
  CLI_EXIT_RUNTIME = 1,   /* runtime failure (output not writable, memory) */
  CLI_EXIT_USAGE = 2,     /* bad command line */
  CLI_EXIT_INPUT = 3,     /* invalid input file or parameter */
  CLI_EXIT_NOCONV = 4,    /* fit did not converge / some batch files failed */
  CLI_EXIT_INTERRUPTED = 130 /* stopped by SIGINT or SIGTERM */
};

/* One option of a command. */
struct cli_opt {
  const char *name;   /* long name without dashes */
  int short_name;     /* single letter, or 0 */
  const char *arg;    /* argument placeholder, NULL for a flag */
  const char *help;   /* one line */
};

/* One subcommand. */
struct cli_command {
  const char *name;                 /* e.g. "model" */
  const char *summary;              /* one line for `pulsefit --help` */
  const char *usage;                /* the synopsis after "pulsefit NAME" */
  const char *description;          /* a paragraph for --help and the man page */
  const struct cli_opt *opts;       /* terminated by {NULL} */
  int (*run)(int argc, char **argv);/* argv[0] is the command name */
};

/* All commands, terminated by {NULL}. */
extern const struct cli_command *const cli_commands[];

/* "pulsefit: error: MSG" on stderr. */
void cli_error(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* "pulsefit: warning: MSG" on stderr. */
void cli_warn(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* Prints a usage error with a hint to --help; returns CLI_EXIT_USAGE. */
int cli_usage_error(const struct cli_command *cmd, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

/* Prints err ("pulsefit: error: FILE:LINE: msg") and maps the status of an
 * input problem to its exit code (3 for bad input, 1 for runtime). */
int cli_fail(enum pf_status st, const struct pf_error *err);

/* Prints the --help text of cmd to f. */
void cli_print_help(const struct cli_command *cmd, FILE *f);

/* Parses argv with cmd's option table. Calls handle(user, long name, optarg)
 * for each option (returns 0 to accept, or an exit code); handles --help.
 * On return *first_arg is the index of the first positional argument.
 * Returns -1 to go on, or an exit code to return (0 after --help). */
int cli_parse(const struct cli_command *cmd, int argc, char **argv,
              int (*handle)(void *user, const char *name, const char *arg),
              void *user, int *first_arg);

/* Parses "NUMBER[UNIT]" (e.g. "1", "500ms", "2 s") of dimension dim; a
 * bare number is in default_unit. Returns 0 on success. */
int cli_parse_quantity(const char *text, enum pf_dim dim,
                       const char *default_unit, double *out);

/* Parses a whole non-negative integer. Returns 0 on success. */
int cli_parse_count(const char *text, long *out);

#endif
