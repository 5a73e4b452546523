/* cmd_fit.c: `pulsefit fit DATA... --params P.ini -o OUTDIR`: fits the
 * model to one recording, or jointly to an aortic-radial pair given as
 * SITE=FILE, and writes the report, fitted parameters, residuals and plot. */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"
#include "fit_opts.h"
#include "pulsefit/fit.h"
#include "report/fit_job.h"
#include "report/fit_output.h"
#include "pulsefit/waveform.h"

enum fit_opt { FIT_PARAMS = 1, FIT_OUTPUT, FIT_ONE_BEAT, FIT_QUIET };

static const struct cli_opt fit_opts[] = {
    {FIT_PARAMS, "params", 'p', "FILE", "parameter file with free parameters (fit LO HI); required"},
    {FIT_OUTPUT, "output", 'o', "DIR", "output folder (created, with its parents, if missing); required"},
    CLI_FIT_OPTS
    {FIT_ONE_BEAT, "one-beat", 0, NULL, "each pressure file is one beat (as recover --dump and "
     "inspect --beat-out write it): no beat detection, used whole"},
    {FIT_QUIET, "quiet", 'q', NULL, "print nothing but errors"},
    CLI_OPT_END};

static int run_fit(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_fit = {
    "fit", "fit the model to a recording or an aortic-radial pair",
    "[SITE=]FILE [SITE=FILE] [SITE.u=VELOCITY.csv] --params P.ini -o OUTDIR [OPTIONS]",
    "Fits the free parameters of P.ini (those marked 'fit LO HI') to the\n"
    "representative beat of FILE (see 'pulsefit inspect'). With several\n"
    "SITE=FILE arguments the sites are fitted jointly: they share the solitary\n"
    "pulse P_s and P_ref, and keep their own terms and u_c. SITE.u=FILE adds a\n"
    "measured flow-velocity beat of SITE (m/s or cm/s), fitted as the model's\n"
    "mean velocity (Eq. 60; --velocity-noise-m-s). Writes\n"
    "OUTDIR/STEM.json, STEM.ini, STEM.residuals.csv and STEM.png.\n"
    "Exit status 0 ok, 3 invalid input, 4 not converged or not fittable\n"
    "(the report is still written).",
    fit_opts, handle, run_fit};

/* Options of one run. */
struct fit_args {
  const char *params, *outdir;   /* --params, -o */
  struct pf_fit_options fo;      /* fit options */
  struct pf_read_opts ro;        /* input options */
  double resample_hz;            /* --resample; < 0 = automatic */
  enum pf_plot_format plot_fmt;  /* --plot-format */
  int quiet;                     /* --quiet */
};

/* SIGINT/SIGTERM: while no output is being written, stop at once (nothing
 * of this run is on disk but the output folder); while the outputs are in
 * temporary files, ask the job to publish none of them, and exit 130 after
 * it removed them. The only state a signal handler can reach. */
static volatile sig_atomic_t stop_requested, writing_outputs;
/* The copy of standard input, removed by the handler too (unlink and rmdir
 * are async-signal-safe); set before the handler is installed. */
static char stdin_copy[4200], stdin_dir[4200];

static void on_signal(int sig) {
  (void)sig;
  stop_requested = 1;
  if (!writing_outputs) {
    if (stdin_copy[0] != '\0') {
      unlink(stdin_copy);
      rmdir(stdin_dir);
    }
    static const char msg[] = "pulsefit: error: interrupted: no output written\n";
    ssize_t w = write(STDERR_FILENO, msg, sizeof msg - 1);
    (void)w;
    _exit(CLI_EXIT_INTERRUPTED);
  }
}

static void catch_signals(void) {
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);
}

static int handle(void *user, int id, const char *arg) {
  struct fit_args *a = user;
  switch ((enum fit_opt)id) {
    case FIT_PARAMS: a->params = arg; return 0;
    case FIT_OUTPUT: a->outdir = arg; return 0;
    case FIT_ONE_BEAT: a->ro.one_beat = 1; return 0;
    case FIT_QUIET: a->quiet = 1; return 0;
  }
  const struct cli_fit_targets t = {&a->fo, &a->ro, &a->resample_hz, &a->plot_fmt};
  return cli_fit_opt(&cmd_fit, &t, id, arg);
}

/* 1 when arg is "SITE.u=FILE" (a velocity recording), not a file of that
 * name. */
static int is_velocity_arg(const char *arg) {
  const char *eq = strchr(arg, '=');
  struct stat sb;
  return eq != NULL && eq - arg >= 3 && eq[-2] == '.' && eq[-1] == 'u' && stat(arg, &sb) != 0;
}

/* Resolves "SITE.u=FILE" into v. Returns an exit code. */
static int resolve_velocity(const struct pf_params *p, const char *arg,
                            struct pf_job_velocity *v) {
  const char *eq = strchr(arg, '=');
  char name[PF_NAME_MAX];
  size_t len = (size_t)(eq - arg) - 2;
  if (len >= sizeof name)
    return cli_usage_error(&cmd_fit, "%s: no such site", arg);
  memcpy(name, arg, len);
  name[len] = '\0';
  v->site = pf_params_site_index(p, name);
  v->path = eq + 1;
  v->beat = NULL;
  if (v->site < 0)
    return cli_usage_error(&cmd_fit, "%s has no site '%s' for the velocity recording %s",
                           p->file, name, v->path);
  if (strcmp(v->path, "-") == 0)
    return cli_usage_error(&cmd_fit, "a velocity recording cannot be read from standard input");
  int rc = cli_check_recording(v->path);
  if (rc != CLI_EXIT_OK) return rc;
  struct pf_error err = {0};
  enum pf_status st = pf_fit_job_load_velocity(v, &err);
  return st == PF_OK ? CLI_EXIT_OK : cli_fail(st, &err);
}

/* Resolves "[SITE=]FILE" against the sites of p. -1 after a usage error. */
static int resolve_site(const struct pf_params *p, const char *arg, const char **path) {
  const char *eq = strchr(arg, '=');
  struct stat sb;
  if (eq != NULL && (size_t)(eq - arg) < PF_NAME_MAX) {
    char name[PF_NAME_MAX];
    memcpy(name, arg, (size_t)(eq - arg));
    name[eq - arg] = '\0';
    int s = pf_params_site_index(p, name);
    if (s >= 0) { *path = eq + 1; return s; }
    if (stat(arg, &sb) != 0 && eq > arg) { /* not a file whose name holds '=' */
      char sites[PF_MAX_SITES * (PF_NAME_MAX + 2)] = "";
      for (int k = 0; k < p->n_sites; k++)
        snprintf(sites + strlen(sites), sizeof sites - strlen(sites), "%s%s", k ? ", " : "",
                 p->site[k].name);
      char preset[PF_NAME_MAX + 16], hint[PF_NAME_MAX + 64] = "";
      snprintf(preset, sizeof preset, "fits/%s.ini", name);
      if (access(preset, R_OK) == 0) snprintf(hint, sizeof hint, " (e.g. %s)", preset);
      if (p->n_sites == 1)
        cli_usage_error(&cmd_fit, "%s has no site '%s' (its one site is %s): write %s=%s or "
                        "just %s, or give a parameter file with a site '%s'%s", p->file, name,
                        sites, sites, eq + 1, eq + 1, name, hint);
      else
        cli_usage_error(&cmd_fit, "%s has no site '%s': name one of its sites (%s) as SITE=%s",
                        p->file, name, sites, eq + 1);
      return -1;
    }
  }
  *path = arg;
  if (p->n_sites == 1) return 0;
  cli_usage_error(&cmd_fit, "%s has %d sites: name the site of %s as SITE=%s", p->file,
                  p->n_sites, arg, arg);
  return -1;
}

/* Reads and (if asked) resamples one input's beat. Returns an exit code. */
static int load_input(const struct fit_args *a, struct pf_job_input *in) {
  struct pf_error err = {0};
  enum pf_status st = pf_fit_job_load(in, &a->ro, a->resample_hz, &err);
  if (st != PF_OK) return cli_fail(st, &err);
  if (!a->quiet)
    for (int k = 0; k < in->rep.n_warnings; k++) cli_warn("%s: %s", in->path, in->rep.warning[k]);
  return CLI_EXIT_OK;
}

/* N, k, dof, chi^2, reduced chi^2, AIC, BIC (docs/fitting.md, "Statistics"),
 * and the BIC table of --terms auto. */
static void print_statistics(FILE *f, const struct pf_fit_result *res) {
  fprintf(f, "statistics: N %d (", res->n_data_total);
  for (int d = 0; d < res->n_sites; d++)
    fprintf(f, "%s%s %zu", d ? ", " : "", res->fitted.site[res->site[d].site].name,
            res->site[d].n);
  fprintf(f, "), k %d free (with the linearly solved), dof %d\n", res->n_free, res->dof);
  fprintf(f, "            chi2 %.6g, reduced chi2 %.4g (sigma %.4g mmHg, %s), AIC %.2f, "
             "BIC %.2f\n", res->chi2, res->redchi2, res->noise_mmhg,
          res->noise_given ? "given by --noise-mmHg" : "estimated from the residual; chi2 = SSR "
                                                       "in mmHg^2",
          res->aic, res->bic);
  if (res->n_term_models == 0) return;
  fprintf(f, "terms auto (lowest BIC kept):\n  %-16s %12s %4s %12s  %s\n", "terms", "SSR_mmHg2",
          "k", "BIC", "status");
  for (int i = 0; i < res->n_term_models; i++) {
    const struct pf_fit_term_model *t = &res->term_model[i];
    char cnt[96] = "";
    for (int d = 0; d < res->n_sites; d++)
      snprintf(cnt + strlen(cnt), sizeof cnt - strlen(cnt), "%s%s=%d", d ? "," : "",
               res->fitted.site[res->site[d].site].name, t->terms[d]);
    fprintf(f, "  %-16s %12.6g %4d %12.2f  %s%s\n", cnt, t->ssr_mmhg2, t->n_free, t->bic,
            pf_fit_term_model_status(t), i == res->term_model_kept ? "  <- kept" : "");
  }
}

/* The pairs of free parameters with |r| > 0.9. */
static void print_correlations(FILE *f, const struct pf_fit_result *res) {
  int p = res->n_free, any = 0;
  for (int i = 0; i < p; i++)
    for (int j = i + 1; j < p; j++) {
      double r = res->corr[i * p + j];
      if (!(fabs(r) > PF_FIT_CORR_LISTED)) continue;
      if (!any++) fprintf(f, "correlations with |r| > %.1f:\n", PF_FIT_CORR_LISTED);
      fprintf(f, "  %-16s ~ %-16s r = %+.3f\n", res->param[i].qname, res->param[j].qname, r);
    }
}

/* The note after a parameter's row: at a bound, the kappa cap, and the
 * side the fit wanted to go past (docs/cli.md, "Fit status"). */
static const char *bound_note(const struct pf_fit_param *p) {
  if (p->at_cap) return p->wanted_past_bound ? "  (at bound: the kappa cap; wanted above)" : "  (at bound: the kappa cap)";
  if (!p->at_bound) return "";
  if (p->at_edge)
    return p->wanted_past_bound < 0 ? "  (at bound: its search box; wanted below)"
           : p->wanted_past_bound > 0 ? "  (at bound: its search box; wanted above)"
                                      : "  (at bound: its search box)";
  return p->wanted_past_bound < 0 ? "  (at bound: wanted below)"
         : p->wanted_past_bound > 0 ? "  (at bound: wanted above)" : "  (at bound)";
}

/* The terminal summary: status, quality, parameters with CIs. */
static void print_summary(FILE *f, const struct pf_fit_result *res, const char *outdir,
                          const char *stem, enum pf_plot_format plot_fmt) {
  fprintf(f, "status: %s%s%s\n", pf_fit_result_status(res), res->message[0] ? " — " : "",
          res->message);
  for (int d = 0; d < res->n_sites; d++) {
    const struct pf_fit_site *s = &res->site[d];
    fprintf(f, "site %-8s RMSE %.3f mmHg, max |res| %.3f, dense-grid max dev %.3f, R² %.4f\n",
            res->fitted.site[s->site].name, s->rmse_mmhg, s->max_abs_residual_mmhg,
            s->dense_max_dev_mmhg, s->r2);
    if (s->n_velocity > 0)
      fprintf(f, "         velocity: %d recording%s, %zu samples, RMSE %.4f m/s, max |res| "
                 "%.4f m/s\n", s->n_velocity, s->n_velocity == 1 ? "" : "s", s->velocity_n,
              s->velocity_rmse_m_s, s->velocity_max_abs_residual_m_s);
    if (s->u_c_n_sets > 0) {
      fprintf(f, "         u_c 95%% set (%s profile)", s->u_c_profile_mode == PF_FIT_PROFILE_GLOBAL ? "global" : "local");
      for (int k = 0; k < s->u_c_n_sets; k++)
        fprintf(f, "%s[%.4g, %.4g]", k ? " u " : " ", s->u_c_set[k][0], s->u_c_set[k][1]);
      fprintf(f, " m/s: %s\n", pf_uc_ident_name(s->u_c_ident));
    }
    if (s->dense_max_dev_mmhg > s->max_abs_residual_mmhg + 1.0)
      fprintf(f, "warning: between the samples the fit leaves the data by %.2f mmHg more than at "
                 "them (a front steeper than the samples show, e.g. q < 2; docs/fitting.md)\n",
              s->dense_max_dev_mmhg - s->max_abs_residual_mmhg);
  }
  if (res->status != PF_FIT_FAILED) print_statistics(f, res);
  fprintf(f, "%-16s %14s %12s   %-27s %12s %s\n", "parameter", "value", "stderr", "95% CI",
          "init", "unit");
  for (int i = 0; i < res->n_free; i++) {
    const struct pf_fit_param *p = &res->param[i];
    fprintf(f, "%-16s %14.6g %12.4g   [%11.5g, %11.5g] %12.5g %s%s\n", p->qname, p->value,
            p->stderr_, p->ci95_lo, p->ci95_hi, p->init, p->info->si_unit, bound_note(p));
  }
  for (int k = 0; k < res->n_profiled; k++) { /* --profile NAME */
    const struct pf_fit_param_profile *g = &res->profiled[k];
    fprintf(f, "%-16s 95%% set (global profile, %d fits)", g->qname, g->fits);
    for (int j = 0; j < g->n_sets; j++)
      fprintf(f, "%s[%.5g, %.5g]", j ? " u " : " ", g->set[j][0], g->set[j][1]);
    fprintf(f, "%s: %s\n", g->n_sets ? "" : " none", pf_uc_ident_name(g->ident));
  }
  if (res->n_profiled > 0)
    fprintf(f, "(the other parameters' 95%% CI: Wald, the Student t interval of the stderr)\n");
  print_correlations(f, res);
  if (res->degeneracy[0]) fprintf(f, "warning: %s: not recovered by the data\n", res->degeneracy);
  for (int b = 0; b < PF_FIT_N_FLAGS; b++) {
    if (!(res->flags & (1u << b))) continue;
    fprintf(f, "flag: %s", pf_fit_flag_name(1u << b));
    /* past_bound names each parameter and the side it wanted to go */
    for (int i = 0, n = 0; (1u << b) == PF_FIT_FLAG_PAST_BOUND && i < res->n_free; i++)
      if (res->param[i].wanted_past_bound)
        fprintf(f, "%s%s %s", n++ ? ", " : ": ", res->param[i].qname,
                res->param[i].wanted_past_bound < 0 ? "below" : "above");
    fprintf(f, "\n");
  }
  if (res->flag_detail[0]) fprintf(f, "warning: %s\n", res->flag_detail);
  if (res->tries > 1) {
    fprintf(f, "tries %d, RMSE of each:", res->tries);
    for (int k = 0; k < res->tries; k++) fprintf(f, " %.4g", res->try_rmse_mmhg[k]);
    fprintf(f, " mmHg (the best is reported)\n");
  }
  fprintf(f, "starts %d (%d at the best optimum; optimum confirmed by %d), %ld evaluations, "
             "%.2f s\n", res->starts, res->starts_at_best, res->optimum_confirmed_by,
          res->evaluations, res->time_s);
  int prof = 0;
  for (int d = 0; d < res->n_sites; d++) prof |= res->site[d].u_c_n_profile > 0;
  for (int k = 0; k < res->n_profiled; k++) prof |= res->profiled[k].n > 0;
  const char *ext = plot_fmt == PF_PLOT_SVG ? "svg" : "png";
  fprintf(f, "wrote %s/%s.{json,ini,residuals.csv%s%s%s%s}\n", outdir, stem,
          res->status == PF_FIT_FAILED ? "" : ",", res->status == PF_FIT_FAILED ? "" : ext,
          res->status != PF_FIT_FAILED && prof ? ",u_c_profile." : "",
          res->status != PF_FIT_FAILED && prof ? ext : "");
}

/* Fits and writes (pf_fit_job_fit_write); the inputs are loaded. Returns
 * the exit code. */
static int fit_and_write(struct fit_args *a, const struct pf_params *p, struct pf_job_input *in,
                         int n, const struct pf_job_velocity *vel, int nv) {
  struct pf_fit_job *job = calloc(1, sizeof *job);
  struct pf_fit_result *res = pf_fit_result_alloc();
  struct pf_error err = {0};
  enum pf_job_stage stage = PF_JOB_DONE;
  int rc = job && res ? CLI_EXIT_OK : CLI_EXIT_RUNTIME;
  if (rc == CLI_EXIT_OK) {
    *job = (struct pf_fit_job){.params_path = a->params, .params = p, .fo = &a->fo,
                               .ro = &a->ro, .resample_hz = a->resample_hz,
                               .outdir = a->outdir, .plot_fmt = a->plot_fmt,
                               .tool_version = PF_VERSION, .n_inputs = n,
                               .stop = &stop_requested, .writing = &writing_outputs};
    memcpy(job->input, in, (size_t)n * sizeof *in);
    job->n_velocity = nv;
    if (nv > 0) memcpy(job->velocity, vel, (size_t)nv * sizeof *vel);
    enum pf_status st = pf_fit_job_fit_write(job, res, &stage, &err);
    if (stop_requested) {
      cli_error(st == PF_OK ? "interrupted after the outputs were written"
                            : "interrupted while writing: no output written");
      rc = CLI_EXIT_INTERRUPTED;
    } else if (st != PF_OK)
      rc = stage == PF_JOB_OUTDIR || (stage == PF_JOB_WRITE && st != PF_ERR_INVALID)
               ? (cli_fail(st, &err), CLI_EXIT_RUNTIME)
               : cli_fail(st, &err);
  }
  if (rc == CLI_EXIT_OK) {
    if (!a->quiet) print_summary(stdout, res, a->outdir, job->stem, a->plot_fmt);
    if (res->status != PF_FIT_OK) {
      if (!a->quiet) cli_error("fit %s: %s", pf_fit_status_name(res->status), res->message);
      rc = CLI_EXIT_NOCONV;
    }
  }
  free(job);
  pf_fit_result_free(res);
  return rc;
}

/* '-' is standard input, read once: into a temporary file (stdin_path),
 * since a fit reads and hashes its files by name (STEM "stdin"); the
 * signal handler learns the copy too. Returns an exit code. */
static int spool_stdin(struct fit_args *a, char **args, int n, char *stdin_path, size_t size) {
  int dashes = strcmp(a->params, "-") == 0, rc = CLI_EXIT_OK;
  for (int i = 0; i < n; i++) {
    const char *eq = strchr(args[i], '=');
    dashes += strcmp(args[i], "-") == 0 || (eq != NULL && strcmp(eq + 1, "-") == 0);
  }
  if (dashes > 1)
    return cli_usage_error(&cmd_fit, "standard input ('-') can be read once, it is given %d times",
                           dashes);
  if (dashes == 1) rc = cli_stdin_file(stdin_path, size);
  if (rc == CLI_EXIT_OK && strcmp(a->params, "-") == 0) a->params = stdin_path;
  if (rc == CLI_EXIT_OK && stdin_path[0] != '\0') {
    snprintf(stdin_copy, sizeof stdin_copy, "%s", stdin_path);
    snprintf(stdin_dir, sizeof stdin_dir, "%s", stdin_path);
    char *slash = strrchr(stdin_dir, '/');
    if (slash != NULL) *slash = '\0';
  }
  return rc;
}

/* The output folder, made (with its parents) and checked writable before
 * the fit, so that a fit is never lost to it; *made says this run made it
 * (it is removed again if nothing was written). Returns an exit code. */
static int prepare_outdir(const char *outdir, int *made) {
  struct stat sb;
  struct pf_error err = {0};
  *made = stat(outdir, &sb) != 0;
  enum pf_status st = pf_fit_job_ensure_dir(outdir, &err);
  if (st != PF_OK) return (cli_fail(st, &err), CLI_EXIT_RUNTIME);
  if (access(outdir, W_OK | X_OK) != 0) {
    cli_error("%s: cannot write into the output folder: %s", outdir, strerror(errno));
    return CLI_EXIT_RUNTIME;
  }
  return CLI_EXIT_OK;
}

/* Resolves and reads the recordings args[0..n-1] into in. Returns an exit
 * code. */
static int load_all(struct fit_args *a, const struct pf_params *p, char **args, int n,
                    const char *stdin_path, struct pf_job_input *in) {
  int rc = CLI_EXIT_OK;
  for (int i = 0; i < n && rc == CLI_EXIT_OK; i++) {
    in[i].site = resolve_site(p, args[i], &in[i].path);
    for (int j = 0; j < i && in[i].site >= 0; j++)
      if (in[j].site == in[i].site) {
        cli_usage_error(&cmd_fit, "site %s is given twice", p->site[in[i].site].name);
        in[i].site = -1;
      }
    if (in[i].site < 0) return CLI_EXIT_USAGE;
    if (strcmp(in[i].path, "-") == 0) in[i].path = stdin_path;
    if ((rc = cli_check_recording(in[i].path)) == CLI_EXIT_OK) rc = load_input(a, &in[i]);
  }
  return rc;
}

static int run_fit(int argc, char **argv) {
  struct fit_args a = {0};
  pf_fit_options_init(&a.fo);
  pf_read_opts_init(&a.ro);
  a.resample_hz = -1;
  a.plot_fmt = PF_PLOT_PNG;
  int first, r = cli_parse(&cmd_fit, argc, argv, &a, &first);
  if (r >= 0) return r;
  /* Pressure recordings first, velocity ones ("SITE.u=FILE") apart. */
  char *pargs[PF_FIT_MAX_DATA + PF_JOB_MAX_VELOCITY], *vargs[PF_JOB_MAX_VELOCITY];
  int n = 0, nv = 0;
  for (int i = first; i < argc; i++) {
    if (is_velocity_arg(argv[i])) {
      if (nv == PF_JOB_MAX_VELOCITY)
        return cli_usage_error(&cmd_fit, "at most %d velocity recordings", PF_JOB_MAX_VELOCITY);
      vargs[nv++] = argv[i];
    } else if (n < PF_FIT_MAX_DATA + PF_JOB_MAX_VELOCITY) {
      pargs[n++] = argv[i];
    } else {
      n++;
    }
  }
  if (a.params == NULL) return cli_usage_error(&cmd_fit, "--params FILE is required");
  if (a.outdir == NULL) return cli_usage_error(&cmd_fit, "-o OUTDIR is required");
  if (strcmp(a.outdir, "-") == 0)
    return cli_usage_error(&cmd_fit, "-o takes a folder for the four outputs; '-' (stdout) "
                           "cannot hold them");
  if (n < 1 || n > PF_FIT_MAX_DATA)
    return cli_usage_error(&cmd_fit, "expected 1 to %d recordings, got %d", PF_FIT_MAX_DATA, n);
  struct pf_params *p = malloc(sizeof *p);
  struct pf_job_input in[PF_FIT_MAX_DATA] = {0};
  char stdin_path[4200] = "";
  struct pf_job_velocity vel[PF_JOB_MAX_VELOCITY] = {0};
  int made = 0, rc = p ? spool_stdin(&a, pargs, n, stdin_path, sizeof stdin_path)
                       : CLI_EXIT_RUNTIME;
  if (rc == CLI_EXIT_OK) rc = cli_read_params(a.params, p);
  if (rc == CLI_EXIT_OK) { /* --profile NAME: a free parameter of the file */
    struct pf_error perr = {0};
    if (pf_fit_check_profile_params(p, a.fo.profile_params, &perr) != PF_OK)
      rc = cli_usage_error(&cmd_fit, "%s: %s", a.params, perr.msg);
  }
  if (rc == CLI_EXIT_OK) catch_signals(); /* before the output folder exists */
  if (rc == CLI_EXIT_OK) rc = prepare_outdir(a.outdir, &made);
  if (rc == CLI_EXIT_OK) rc = load_all(&a, p, pargs, n, stdin_path, in);
  for (int k = 0; k < nv && rc == CLI_EXIT_OK; k++) rc = resolve_velocity(p, vargs[k], &vel[k]);
  if (rc == CLI_EXIT_OK) rc = fit_and_write(&a, p, in, n, vel, nv);
  if (made && rc != CLI_EXIT_OK && rc != CLI_EXIT_NOCONV) rmdir(a.outdir); /* only if empty */
  for (int i = 0; i < n; i++) pf_beat_free(in[i].beat);
  for (int k = 0; k < nv; k++) pf_velocity_free(vel[k].beat);
  if (stdin_path[0] != '\0') cli_stdin_release(stdin_path);
  free(p);
  return rc;
}
