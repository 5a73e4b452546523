/* fit_opts.h: the options `pulsefit fit` and `pulsefit batch` share: one
 * table fragment for their option tables (and so for --help and the man
 * page) and one handler, so the two commands cannot drift apart. The
 * options are the lines of PF_FIT_SETTINGS (src/batch/fit_settings.h),
 * the list the resume hash and summary.json are made from too. */
#ifndef PULSEFIT_CLI_FIT_OPTS_H
#define PULSEFIT_CLI_FIT_OPTS_H

#include "batch/fit_settings.h"
#include "cli.h"
#include "pulsefit/fit.h"
#include "report/plot.h"
#include "pulsefit/waveform.h"

/* Ids of the shared options (above those of any command's own enum): one
 * per line of PF_FIT_SETTINGS, CLI_FIT_SEED = 1000, ... */
#define CLI_FIT_ID(id, opt, arg, help, key) CLI_FIT_##id,
enum cli_fit_opt_id { CLI_FIT_BEFORE_FIRST = 999, PF_FIT_SETTINGS(CLI_FIT_ID) };

/* Entries of struct cli_opt, for the middle of a command's table (each
 * with its comma): one per line of PF_FIT_SETTINGS. */
#define CLI_FIT_ENTRY(id, opt, arg, help, key) {CLI_FIT_##id, opt, 0, arg, help},
#define CLI_FIT_OPTS PF_FIT_SETTINGS(CLI_FIT_ENTRY)

/* Where the shared options go. */
struct cli_fit_targets {
  struct pf_fit_options *fo;     /* fit options */
  struct pf_read_opts *ro;       /* input options */
  double *resample_hz;           /* --resample (< 0: automatic) */
  enum pf_plot_format *plot_fmt; /* --plot-format */
};

/* Handles option id if it is one of CLI_FIT_OPTS: returns 0 when done,
 * an exit code after a usage error, or CLI_OPT_UNHANDLED when id is not a
 * shared option. */
int cli_fit_opt(const struct cli_command *cmd, const struct cli_fit_targets *t, int id,
                const char *arg);

#endif
