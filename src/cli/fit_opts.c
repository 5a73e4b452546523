/* fit_opts.c: the options `pulsefit fit` and `pulsefit batch` share
 * (fit_opts.h). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit_opts.h"

/* A whole number >= min. */
static int count(const struct cli_command *cmd, const char *name, const char *arg, long min,
                 long *out) {
  if (cli_parse_count(arg, out) != 0 || *out < min)
    return cli_usage_error(cmd, "--%s needs a whole number >= %ld, got '%s'", name, min, arg);
  return 0;
}

/* A finite number > 0 (>= 0 where zero_ok). */
static int real(const struct cli_command *cmd, const char *name, const char *arg, int zero_ok,
                double *out) {
  char *end = NULL;
  errno = 0;
  double d = strtod(arg, &end);
  if (end == arg || *end != '\0' || errno || !isfinite(d) || d < 0 || (d == 0 && !zero_ok))
    return cli_usage_error(cmd, "--%s needs a positive number, got '%s'", name, arg);
  *out = d;
  return 0;
}

int cli_fit_opt(const struct cli_command *cmd, const struct cli_fit_targets *t, int id,
                const char *arg) {
  struct pf_fit_options *fo = t->fo;
  long v;
  int r;
  switch ((enum cli_fit_opt_id)id) {
    case CLI_FIT_NO_PROFILE: fo->profile_u_c = PF_FIT_PROFILE_OFF; return 0;
    case CLI_FIT_PROFILE:
      if (strcmp(arg, "off") == 0) fo->profile_u_c = PF_FIT_PROFILE_OFF;
      else if (strcmp(arg, "local") == 0) fo->profile_u_c = PF_FIT_PROFILE_LOCAL;
      else if (strcmp(arg, "global") == 0) fo->profile_u_c = PF_FIT_PROFILE_GLOBAL;
      else if (strchr(arg, '.') == NULL || pf_fit_add_profile_param(fo, arg) != 0)
        return cli_usage_error(cmd, "--profile is off, local, global (u_c's profile) or a free "
                               "parameter SECTION.KEY (e.g. F.c; at most %d), not '%s'",
                               PF_FIT_MAX_PROFILED, arg);
      return 0;
    case CLI_FIT_NO_STAGES: fo->staged = 0; return 0;
    case CLI_FIT_TERMS:
      if (strcmp(arg, "auto") == 0) fo->terms_auto = 1;
      else if (strcmp(arg, "all") == 0) fo->terms_auto = 0;
      else return cli_usage_error(cmd, "--terms is auto or all, not '%s'", arg);
      return 0;
    case CLI_FIT_NOISE:
    case CLI_FIT_NOISE_LC: return real(cmd, "noise-mmHg", arg, 0, &fo->noise_mmhg);
    case CLI_FIT_SIGNAL: t->ro->signal = arg; return 0;
    case CLI_FIT_FROM:
    case CLI_FIT_TO:
      if (cli_parse_record_time(arg, id == CLI_FIT_FROM ? &t->ro->from_s : &t->ro->to_s) != 0)
        return cli_usage_error(cmd, "--%s needs a time >= 0 (seconds or hh:mm:ss), got '%s'",
                               id == CLI_FIT_FROM ? "from" : "to", arg);
      if (t->ro->to_s > 0 && t->ro->to_s <= t->ro->from_s)
        return cli_usage_error(cmd, "--to must be after --from");
      return 0;
    case CLI_FIT_FORMAT:
      cli_warn_renamed(cmd, "--format", "--input-format");
      return cli_input_format(cmd, arg, &t->ro->format);
    case CLI_FIT_INPUT_FORMAT: return cli_input_format(cmd, arg, &t->ro->format);
    case CLI_FIT_SEED:
      if ((r = count(cmd, "seed", arg, 0, &v)) != 0) return r;
      fo->seed = (unsigned long)v;
      return 0;
    case CLI_FIT_TRIES:
      if ((r = count(cmd, "tries", arg, 1, &v)) != 0) return r;
      if (v > PF_FIT_MAX_TRIES)
        return cli_usage_error(cmd, "--tries is at most %d, got '%s'", PF_FIT_MAX_TRIES, arg);
      fo->tries = (int)v;
      return 0;
    case CLI_FIT_CONFIRM_RUNS:
      if ((r = count(cmd, "confirm-runs", arg, 0, &v)) != 0) return r;
      fo->confirm_runs = (int)fmin((double)v, PF_FIT_MAX_TRIES - 1);
      return 0;
    case CLI_FIT_STARTS:
      if ((r = count(cmd, "starts", arg, 1, &v)) != 0) return r;
      fo->n_starts = (int)fmin((double)v, 256);
      return 0;
    case CLI_FIT_MAXEVAL:
      if ((r = count(cmd, "maxeval", arg, 10, &v)) != 0) return r;
      fo->maxeval = v;
      return 0;
    case CLI_FIT_ALGORITHM:
      if (!pf_fit_algorithm_known(arg))
        return cli_usage_error(cmd, "unknown --algorithm '%s' (known: %s)", arg,
                               pf_fit_algorithm_list());
      snprintf(fo->algorithm, sizeof fo->algorithm, "%s", arg);
      return 0;
    case CLI_FIT_PLOT_FORMAT:
      *t->plot_fmt = strcmp(arg, "svg") == 0   ? PF_PLOT_SVG
                     : strcmp(arg, "png") == 0 ? PF_PLOT_PNG
                                               : PF_PLOT_NONE;
      if (*t->plot_fmt == PF_PLOT_NONE) return cli_usage_error(cmd, "--plot-format is png or svg");
      return 0;
    case CLI_FIT_MAX_OMEGA: return real(cmd, "max-omega", arg, 0, &fo->max_omega_rad_s);
    case CLI_FIT_RESAMPLE: return real(cmd, "resample", arg, 1, t->resample_hz);
    case CLI_FIT_RATE: return real(cmd, "rate", arg, 0, &t->ro->rate_hz);
    case CLI_FIT_VELOCITY_NOISE:
      return real(cmd, "velocity-noise-m-s", arg, 0, &fo->velocity_noise_m_s);
    case CLI_FIT_BEFORE_FIRST: break; /* no option */
  }
  return CLI_OPT_UNHANDLED;
}
