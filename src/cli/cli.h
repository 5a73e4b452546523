/* cli.h: what the pulsefit subcommands share: exit codes, one-line
 * diagnostics on stderr, option tables (one per command, used by getopt_long,
 * --help and the man page) and quantity parsing with units. */
#ifndef PULSEFIT_CLI_H
#define PULSEFIT_CLI_H

#include <getopt.h>
#include <stdio.h>

#include "pulsefit/status.h"
#include "pulsefit/units.h"
#include "pulsefit/version.h"
#include "pulsefit/waveform.h"

/* The version printed, written in reports and man pages: the library's. */
#define PF_VERSION PF_VERSION_STRING

/* Documented exit codes (docs/cli.md). */
enum cli_exit {
  CLI_EXIT_OK = 0,        /* success */
  CLI_EXIT_RUNTIME = 1,   /* runtime failure (output not writable, memory) */
  CLI_EXIT_USAGE = 2,     /* bad command line */
  CLI_EXIT_INPUT = 3,     /* invalid input file or parameter */
  CLI_EXIT_NOCONV = 4,    /* fit did not converge / some batch files failed */
  CLI_EXIT_INTERRUPTED = 130 /* stopped by SIGINT or SIGTERM */
};

/* One option of a command. id is the command's own enum value (> 0, unique
 * in the table); the handler switches on it. */
struct cli_opt {
  int id;             /* what the handler switches on; 0 ends the table */
  const char *name;   /* long name without dashes */
  int short_name;     /* single letter, or 0 */
  const char *arg;    /* argument placeholder, NULL for a flag */
  const char *help;   /* one line */
};

/* The end of an option table. */
#define CLI_OPT_END {0, NULL, 0, NULL, NULL}

/* What a handler returns for an id it has no case for. cli_parse turns it
 * into a loud internal error (exit 1), so an option can never fall through
 * into another one's meaning. */
#define CLI_OPT_UNHANDLED (-1)

/* A command's option handler: sets the option `id` (of the command's table)
 * from arg (NULL for a flag). Returns 0 to accept, an exit code after a
 * usage error, or CLI_OPT_UNHANDLED. Write it as
 *   switch ((enum my_opt)id) { case ...: ...; return 0; }
 *   return CLI_OPT_UNHANDLED;
 * with no default, so -Wswitch (an error here) names a forgotten case. */
typedef int (*cli_handler)(void *user, int id, const char *arg);

/* One subcommand. */
struct cli_command {
  const char *name;                 /* e.g. "model" */
  const char *summary;              /* one line for `pulsefit --help` */
  const char *usage;                /* the synopsis after "pulsefit NAME" */
  const char *description;          /* a paragraph for --help and the man page */
  const struct cli_opt *opts;       /* terminated by CLI_OPT_END */
  cli_handler handle;               /* sets one option of opts */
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

/* Parses argv with cmd's option table. Calls cmd->handle(user, id, optarg)
 * for each option; handles --help and --version (which takes no other
 * argument). A handler that returns CLI_OPT_UNHANDLED, or a malformed table
 * (id 0 or repeated, a name or letter twice), is an internal error (exit 1).
 * On return *first_arg is the index of the first positional argument.
 * Returns -1 to go on, or an exit code to return (0 after --help). */
int cli_parse(const struct cli_command *cmd, int argc, char **argv, void *user,
              int *first_arg);

/* Checks every command's table and that its handler refuses an id of no
 * option (the hidden `pulsefit --check-options`, run by the tests). Prints
 * each problem; returns the number found. */
int cli_check_commands(FILE *f);

/* Reads the parameter file path ("-": standard input) into p, with the
 * errors a person can act on: a folder, or a recording given where a
 * parameter file belongs, is named as such with the fix. Returns 0 or the
 * exit code after the error was printed. */
struct pf_params;
int cli_read_params(const char *path, struct pf_params *p);

/* Refuses a folder given as a recording ("is a folder, not a recording",
 * with the fix). Returns 0 or the exit code after the error was printed. */
int cli_check_recording(const char *path);

/* Standard input copied once into a private temporary folder as
 * FOLDER/stdin, for a reader that opens its file by name (and hashes it).
 * path (size >= 64) gets the file. Returns 0 or an exit code after the
 * error was printed; cli_stdin_release removes the copy and its folder. */
int cli_stdin_file(char *path, size_t size);
void cli_stdin_release(const char *path);

/* The input format names, one per format, as --help and the errors list
 * them. */
#define CLI_INPUT_FORMATS "auto, csv, sphygmocor-pwa, sphygmocor-summary, wfdb"

/* --input-format NAME of cmd (one of CLI_INPUT_FORMATS; the old spelling
 * "sphygmocor" of fit and batch is taken with a warning, for one version).
 * Returns 0, or the usage error's exit code. */
int cli_input_format(const struct cli_command *cmd, const char *arg,
                     enum pf_input_format *out);

/* The warning for an old option name kept for one version. */
void cli_warn_renamed(const struct cli_command *cmd, const char *old, const char *now);

/* Parses "NUMBER[UNIT]" (e.g. "1", "500ms", "2 s") of dimension dim; a
 * bare number is in default_unit. Returns 0 on success. */
int cli_parse_quantity(const char *text, enum pf_dim dim,
                       const char *default_unit, double *out);

/* Parses a time from the start of a record: seconds with an optional unit
 * ("90", "1.5 min", "500 ms") or WFDB's [[hh:]mm:]ss[.sss] ("1:30",
 * "01:02:03.5"). Returns 0 and *out >= 0 s on success. */
int cli_parse_record_time(const char *text, double *out);

/* Parses a whole non-negative integer. Returns 0 on success. */
int cli_parse_count(const char *text, long *out);

#endif
