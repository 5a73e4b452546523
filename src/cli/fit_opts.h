/* fit_opts.h: the options `pulsefit fit` and `pulsefit batch` share: one
 * table fragment for their option tables (and so for --help and the man
 * page) and one handler, so the two commands cannot drift apart. */
#ifndef PULSEFIT_CLI_FIT_OPTS_H
#define PULSEFIT_CLI_FIT_OPTS_H

#include "cli.h"
#include "pulsefit/fit.h"
#include "report/plot.h"
#include "pulsefit/waveform.h"

/* Ids of the shared options (above those of any command's own enum). */
enum cli_fit_opt_id {
  CLI_FIT_SEED = 1000, CLI_FIT_TRIES, CLI_FIT_ALGORITHM, CLI_FIT_STARTS, CLI_FIT_MAXEVAL,
  CLI_FIT_MAX_OMEGA, CLI_FIT_NO_PROFILE, CLI_FIT_NO_STAGES, CLI_FIT_RESAMPLE, CLI_FIT_FORMAT,
  CLI_FIT_SIGNAL, CLI_FIT_RATE, CLI_FIT_PLOT_FORMAT, CLI_FIT_INPUT_FORMAT, CLI_FIT_PROFILE
};

/* Entries of struct cli_opt, for the middle of a command's table. */
#define CLI_FIT_OPTS                                                                      \
  {CLI_FIT_SEED, "seed", 0, "N", "seed of the start points and of NLopt (default 1)"},                   \
  {CLI_FIT_TRIES, "tries", 0, "N", "keep the best of N fits with seeds S..S+N-1, S = --seed (default 1)"}, \
  {CLI_FIT_ALGORITHM, "algorithm", 0, "NAME", "NLopt algorithm of the global stage (default bobyqa)"},        \
  {CLI_FIT_STARTS, "starts", 0, "N", "starts per stage (default 8 + 8 per new term, 4 + 4 later)"},        \
  {CLI_FIT_MAXEVAL, "maxeval", 0, "N", "cap on the search and polish evaluations (default 200000)"},               \
  {CLI_FIT_MAX_OMEGA, "max-omega", 0, "RAD_S", "cap on eps_b/(2 t_b) (default Nyquist/8)"},                   \
  {CLI_FIT_PROFILE, "profile", 0, "MODE", "u_c's 95% set: global (profile across its bounds), local (inside the fitted basin) or off"}, \
  {CLI_FIT_NO_PROFILE, "no-profile", 0, NULL, "the same as --profile off"},                  \
  {CLI_FIT_NO_STAGES, "no-stages", 0, NULL, "fit all terms at once instead of term by term"},                 \
  {CLI_FIT_RESAMPLE, "resample", 0, "HZ", "resample beats to HZ (default 128 Hz when faster than 192 Hz; 0 = never)"}, \
  {CLI_FIT_INPUT_FORMAT, "input-format", 0, "FMT", "input format: " CLI_INPUT_FORMATS " (default auto)"}, \
  {CLI_FIT_FORMAT, "format", 0, "FMT", "old name of --input-format (goes in the next version)"}, \
  {CLI_FIT_SIGNAL, "signal", 0, "NAME", "signal to use (WFDB name, or SphygmoCor radial|aortic|...-avg)"}, \
  {CLI_FIT_RATE, "rate", 0, "HZ", "sampling rate of a one-column CSV"},                                  \
  {CLI_FIT_PLOT_FORMAT, "plot-format", 0, "png|svg", "format of the plots (default png)"}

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
