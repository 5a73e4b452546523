/* cmd_synth.c: `pulsefit synth` (synthetic beats) and `pulsefit recover`
 * (the recovery study), both over include/pulsefit/synth.h. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "io/output.h"
#include "pulsefit/recover.h"
#include "pulsefit/synth.h"
#include "recover_table.h"

/* The options of synth and recover (one handler serves both). */
enum synth_opt { SY_SITE = 1, SY_RATE, SY_DURATION, SY_NOISE_MMHG, SY_SEED, SY_OUTPUT,
                 SY_TRIALS, SY_PERTURB, SY_STARTS, SY_NO_PROFILE, SY_QUIET,
                 SY_RANDOM, SY_TERMS, SY_PAIR, SY_CASES, SY_NO_STAGES, SY_TRIES, SY_DUMP, SY_CONFIRM,
                 SY_VELOCITY, SY_TERMS_AUTO, SY_SINGLE, SY_NO_CHECK, SY_PROFILE };

static const struct cli_opt synth_opts[] = {
    {SY_SITE, "site", 0, "NAME", "site to synthesise (default: the only site)"},
    {SY_RATE, "rate", 0, "HZ", "sampling rate (default 128)"},
    {SY_DURATION, "duration", 0, "S", "beat length in s (default 0.8)"},
    {SY_NOISE_MMHG, "noise-mmhg", 0, "SD", "Gaussian noise SD in mmHg (default 0)"},
    {SY_SEED, "seed", 0, "N", "noise seed (default 1)"},
    {SY_OUTPUT, "output", 'o', "FILE", "output file of the time_s,pressure_mmHg CSV (default or '-': stdout)"},
    {SY_QUIET, "quiet", 'q', NULL, "no warnings (the output is unchanged)"},
    CLI_OPT_END};

static const struct cli_opt recover_opts[] = {
    {SY_SITE, "site", 0, "NAME", "site (default: the only site)"},
    {SY_TRIALS, "trials", 0, "N", "replicates (default 20)"},
    {SY_RATE, "rate", 0, "HZ", "sampling rate (default 128)"},
    {SY_DURATION, "duration", 0, "S", "beat length in s (default 0.8)"},
    {SY_NOISE_MMHG, "noise-mmhg", 0, "SD", "noise SD in mmHg (default 0.5)"},
    {SY_SEED, "seed", 0, "N", "seed (default 1)"},
    {SY_PERTURB, "perturb", 0, "REL", "log-scale SD of the start perturbation (default 0.2)"},
    {SY_STARTS, "starts", 0, "N", "multi-start count of each fit"},
    {SY_NO_PROFILE, "no-profile", 0, NULL, "skip the u_c profile likelihood in each fit"},
    {SY_RANDOM, "random", 0, "N", "benchmark: N cases drawn at random (no parameter file; docs/validation.md)"},
    {SY_TERMS, "terms", 0, "K", "with --random: terms of the site (default 1)"},
    {SY_PAIR, "pair", 0, NULL, "with --random: joint aorta (1 term) + radial (K terms) fits"},
    {SY_TERMS_AUTO, "terms-auto", 0, NULL, "with --random: fit with --terms auto from a file of K + 1 terms; "
     "prints the share that kept K"},
    {SY_CASES, "cases", 0, NULL, "with --random: one line per case before the tables"},
    {SY_SINGLE, "single", 0, NULL, "with --random --pair: also fit each site's beat alone and compare"},
    {SY_NO_CHECK, "no-profile-check", 0, NULL, "the global u_c profile without its check by whole fits (to measure it)"},
    {SY_PROFILE, "profile", 0, "NAME", "also profile the free parameter NAME (as pulsefit fit --profile NAME; "
     "its coverage is the parameter table's profile95)"},
    {SY_NO_STAGES, "no-stages", 0, NULL, "fit all terms at once (as pulsefit fit --no-stages)"},
    {SY_TRIES, "tries", 0, "N", "keep the best of N seeded fits (as pulsefit fit --tries)"},
    {SY_DUMP, "dump", 0, "DIR", "with --random: write each case's beats, truth and start to DIR"},
    {SY_CONFIRM, "confirm-runs", 0, "N", "more runs while the optimum is unconfirmed (default 3; 0: none)"},
    {SY_VELOCITY, "velocity-noise", 0, "M_S", "with --random: add a velocity channel with this noise SD in m/s (e.g. 0.03)"},
    {SY_QUIET, "quiet", 'q', NULL, "no warnings (the output is unchanged)"},
    CLI_OPT_END};

static int run_synth(int argc, char **argv);
static int run_recover(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_synth = {
    "synth", "synthetic data from a parameter file, with seeded noise",
    "PARAMS.ini [--rate HZ] [--noise-mmhg SD] [--seed N] [-o FILE.csv]",
    "Samples the pressure P (Eq. 21) of one site from t = 0 and adds Gaussian\n"
    "noise. The CSV (time_s,pressure_mmHg) is a valid input of 'pulsefit fit'.",
    synth_opts, handle, run_synth};

const struct cli_command cmd_recover = {
    "recover", "recovery study: fit N seeded synthetic replicates",
    "PARAMS.ini [--trials N] [--rate HZ] [--noise-mmhg SD] [--seed N]\n"
    "       pulsefit recover --random N [--terms K] [--pair] [--velocity-noise M_S] [--seed S]",
    "Generates N noisy replicates from PARAMS.ini, fits each from a perturbed\n"
    "start with the file's free parameters, and reports per parameter the bias,\n"
    "RMSE, 95% CI coverage and the share of estimates within 5% of the truth.\n"
    "With --random, the benchmark of the search: N beats drawn at random in the\n"
    "fitter's shape coordinates (docs/validation.md), each fitted with the\n"
    "default options and by a local fit from the truth; prints the share that\n"
    "reached the optimum, the coverage of each 95% interval and the time.",
    recover_opts, handle, run_recover};

/* Options of both commands. */
struct synth_args {
  const char *site, *output;      /* --site, -o */
  int random_n, terms, pair, cases, single; /* --random, --terms, --pair, --cases, --single */
  double velocity_noise;          /* --velocity-noise, m/s (0: none) */
  const char *dump;               /* --dump */
  struct pf_recover_opts ro;      /* rate, duration, noise, seed, trials, fit options */
  int quiet;                      /* -q */
};

static int number(const char *cmdname, const char *name, const char *arg, double *out) {
  char *end = NULL;
  errno = 0;
  double v = strtod(arg, &end);
  if (end == arg || *end != '\0' || errno || !isfinite(v) || v < 0) {
    cli_error("--%s needs a number >= 0, got '%s'", name, arg);
    fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmdname);
    return CLI_EXIT_USAGE;
  }
  *out = v;
  return 0;
}

static int handle(void *user, int id, const char *arg) {
  struct synth_args *a = user;
  const char *cmd = a->ro.trials >= 0 ? "recover" : "synth";
  double v = 0;
  int r = 0;
  switch ((enum synth_opt)id) {
    case SY_SITE: a->site = arg; return 0;
    case SY_OUTPUT: a->output = arg; return 0;
    case SY_NO_PROFILE: a->ro.fit.profile_u_c = 0; return 0;
    case SY_QUIET: a->quiet = 1; return 0;
    case SY_PAIR: a->pair = 1; return 0;
    case SY_TERMS_AUTO: a->ro.fit.terms_auto = 1; return 0;
    case SY_CASES: a->cases = 1; return 0;
    case SY_SINGLE: a->single = 1; return 0;
    case SY_NO_CHECK: a->ro.fit.profile_check = 0; return 0;
    case SY_NO_STAGES: a->ro.fit.staged = 0; return 0;
    case SY_PROFILE:
      if (strchr(arg, '.') == NULL || pf_fit_add_profile_param(&a->ro.fit, arg) != 0) {
        cli_error("--profile needs a free parameter SECTION.KEY (e.g. F.q; at most %d), got '%s'",
                  PF_FIT_MAX_PROFILED, arg);
        fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmd);
        return CLI_EXIT_USAGE;
      }
      return 0;
    case SY_DUMP: a->dump = arg; return 0;
    case SY_VELOCITY:
      if ((r = number(cmd, "velocity-noise", arg, &v)) != 0) return r;
      if (!(v > 0)) {
        cli_error("--velocity-noise needs a noise SD > 0 in m/s, got '%s'", arg);
        fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmd);
        return CLI_EXIT_USAGE;
      }
      a->velocity_noise = v;
      return 0;
    case SY_CONFIRM:
      if ((r = number(cmd, "confirm-runs", arg, &v)) == 0) a->ro.fit.confirm_runs = (int)fmin(v, 15);
      return r;
    case SY_TRIES:
      if ((r = number(cmd, "tries", arg, &v)) == 0) a->ro.fit.tries = (int)fmin(fmax(v, 1), 16);
      return r;
    case SY_RANDOM:
      if ((r = number(cmd, "random", arg, &v)) != 0) return r;
      if (!(v >= 1)) {
        cli_error("--random needs at least 1 case, got '%s'", arg);
        fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmd);
        return CLI_EXIT_USAGE;
      }
      a->random_n = (int)fmin(v, 100000);
      return 0;
    case SY_TERMS:
      if ((r = number(cmd, "terms", arg, &v)) != 0) return r;
      a->terms = (int)fmin(v, 1000);
      if (a->terms < 1 || a->terms > 6) {
        cli_error("--terms must be 1 to 6, got '%s'", arg);
        fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmd);
        return CLI_EXIT_USAGE;
      }
      return 0;
    case SY_RATE: if ((r = number(cmd, "rate", arg, &v)) == 0) a->ro.rate_hz = v; return r;
    case SY_DURATION:
      if ((r = number(cmd, "duration", arg, &v)) == 0) a->ro.duration_s = v;
      return r;
    case SY_NOISE_MMHG:
      if ((r = number(cmd, "noise-mmhg", arg, &v)) == 0) a->ro.noise_mmhg = v;
      return r;
    case SY_SEED:
      if ((r = number(cmd, "seed", arg, &v)) == 0) a->ro.seed = (unsigned long long)v;
      return r;
    case SY_PERTURB: if ((r = number(cmd, "perturb", arg, &v)) == 0) a->ro.perturb = v; return r;
    case SY_TRIALS:
      if ((r = number(cmd, "trials", arg, &v)) != 0) return r;
      if (!(v >= 1)) {
        cli_error("--trials needs at least 1 replicate, got '%s'", arg);
        fprintf(stderr, "Try 'pulsefit %s --help'.\n", cmd);
        return CLI_EXIT_USAGE;
      }
      a->ro.trials = (int)fmin(v, 100000);
      return 0;
    case SY_STARTS:
      if ((r = number(cmd, "starts", arg, &v)) == 0) a->ro.fit.n_starts = (int)fmin(fmax(v, 1), 256);
      return r;
  }
  return CLI_OPT_UNHANDLED;
}

/* Reads the parameter file and picks the site; returns an exit code. */
static int load(const struct cli_command *cmd, const char *path, const char *site_name,
                struct pf_params *p, int *site) {
  int rc = cli_read_params(path, p);
  if (rc != 0) return rc;
  if (site_name == NULL && p->n_sites != 1)
    return cli_usage_error(cmd, "%s has %d sites; choose one with --site", path, p->n_sites);
  *site = site_name ? pf_params_site_index(p, site_name) : 0;
  if (*site < 0) return cli_usage_error(cmd, "%s has no site '%s'", path, site_name);
  return CLI_EXIT_OK;
}

static int run_synth(int argc, char **argv) {
  struct synth_args a = {0};
  a.ro = (struct pf_recover_opts){.trials = -1, .rate_hz = 128, .duration_s = 0.8, .seed = 1};
  int first, r = cli_parse(&cmd_synth, argc, argv, &a, &first);
  if (r >= 0) return r;
  if (argc - first != 1) return cli_usage_error(&cmd_synth, "expected one parameter file");
  if (a.output && pf_same_file(a.output, argv[first]))
    return cli_usage_error(&cmd_synth, "-o %s would overwrite the parameter file", a.output);
  struct pf_params *p = malloc(sizeof *p);
  int site = 0, rc = p ? load(&cmd_synth, argv[first], a.site, p, &site) : CLI_EXIT_RUNTIME;
  struct pf_beat *b = NULL;
  struct pf_error err = {0};
  enum pf_status st = PF_OK;
  if (rc == CLI_EXIT_OK &&
      (st = pf_synth_beat(p, site, a.ro.rate_hz, a.ro.duration_s, a.ro.noise_mmhg, a.ro.seed,
                          &b, &err)) != PF_OK)
    rc = cli_fail(st, &err);
  if (rc == CLI_EXIT_OK && a.output == NULL) pf_beat_print_csv(b, stdout);
  if (rc == CLI_EXIT_OK && a.output != NULL && (st = pf_beat_write_csv(b, a.output, &err)) != PF_OK) {
    cli_fail(st, &err);
    rc = CLI_EXIT_RUNTIME;
  }
  pf_beat_free(b);
  free(p);
  return rc;
}

/* The coverage of the profile-likelihood intervals, "-" where none. */
static void profile_coverage(const struct pf_recover_param *q, char *buf, size_t size) {
  if (q->profiled == 0) snprintf(buf, size, "-");
  else snprintf(buf, size, "%.0f%%", 100.0 * q->profile_covered / q->profiled);
}

static void print_study(const struct pf_recover_result *res) {
  printf("trials %d, converged %d, median RMSE %.3f mmHg, %.1f s\n", res->trials, res->ok,
         res->rmse_mmhg_median, res->time_s);
  printf("%-16s %13s %13s %13s %13s %11s %10s %9s %9s\n", "parameter", "truth", "bias", "rmse",
         "mean_stderr", "coverage95", "profile95", "within5%", "rel.bias");
  for (int k = 0; k < res->n_param; k++) {
    const struct pf_recover_param *q = &res->param[k];
    char prof[16];
    profile_coverage(q, prof, sizeof prof);
    printf("%-16s %13.6g %13.4g %13.4g %13.4g %10.0f%% %10s %8.0f%% %8.1f%%\n", q->qname,
           q->truth, q->bias, q->rmse, q->mean_stderr, 100.0 * q->covered / fmax(res->ok, 1),
           prof, 100.0 * q->within5 / fmax(res->ok, 1), 100.0 * q->bias / fabs(q->truth));
  }
}

static int run_recover(int argc, char **argv) {
  struct synth_args a = {0};
  a.ro = (struct pf_recover_opts){.trials = 20, .rate_hz = 128, .duration_s = 0.8,
                                  .noise_mmhg = 0.5, .seed = 1, .perturb = 0.2};
  pf_fit_options_init(&a.ro.fit);
  int first, r = cli_parse(&cmd_recover, argc, argv, &a, &first);
  if (r >= 0) return r;
  if (a.random_n > 0) {
    if (argc - first != 0)
      return cli_usage_error(&cmd_recover, "--random takes no parameter file");
    struct pf_recover_random_opts ro;
    pf_recover_random_opts_init(&ro);
    ro.terms = a.terms > 0 ? a.terms : 1;
    ro.pair = a.pair;
    ro.seed = a.ro.seed;
    ro.rate_hz = a.ro.rate_hz;
    ro.noise_mmhg = a.ro.noise_mmhg;
    ro.fit = a.ro.fit; /* the defaults, unless --starts, --no-stages, --tries, --no-profile */
    ro.dump_dir = a.dump;
    ro.velocity_noise_m_s = a.velocity_noise;
    ro.single = a.single;
    return recover_random_main(&ro, a.random_n, a.cases);
  }
  if (a.terms || a.pair || a.cases || a.velocity_noise > 0 || a.ro.fit.terms_auto || a.single)
    return cli_usage_error(&cmd_recover, "--terms, --terms-auto, --pair, --single, --cases and --velocity-noise need --random");
  if (argc - first != 1) return cli_usage_error(&cmd_recover, "expected one parameter file");
  struct pf_params *p = malloc(sizeof *p);
  struct pf_recover_result *res = malloc(sizeof *res);
  int site = 0, rc = p && res ? load(&cmd_recover, argv[first], a.site, p, &site) : CLI_EXIT_RUNTIME;
  struct pf_error err = {0};
  enum pf_status st;
  if (rc == CLI_EXIT_OK && (st = pf_recover_run(p, site, &a.ro, res, &err)) != PF_OK)
    rc = cli_fail(st, &err);
  if (rc == CLI_EXIT_OK) print_study(res);
  free(p);
  free(res);
  return rc;
}
