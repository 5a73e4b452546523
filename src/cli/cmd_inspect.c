/* cmd_inspect.c: `pulsefit inspect FILE`: reads a recording (CSV/TSV,
 * SphygmoCor waveform export, WFDB record), reduces it to one
 * representative beat and prints the format, rate, duration, beats, the
 * pulse indices and the warnings as a table or JSON; --beat-out writes the
 * beat as CSV. A SphygmoCor summary export is listed row by row. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "pulsefit/indices.h"
#include "io/output.h"
#include "pulsefit/waveform.h"

enum inspect_opt { IO_FORMAT = 1, IO_INPUT_FORMAT, IO_SIGNAL, IO_RATE, IO_TIME_COL, IO_PRESSURE_COL, IO_FROM, IO_TO, IO_BEAT_OUT, IO_QUIET };

static const struct cli_opt inspect_opts[] = {
    {IO_FORMAT, "format", 0, "table|json", "output format: a table (default) or json"},
    {IO_INPUT_FORMAT, "input-format", 0, "FMT", "input format: " CLI_INPUT_FORMATS
                                                " (default auto)"},
    {IO_SIGNAL, "signal", 0, "NAME", "WFDB signal by name (ABP) or 0-based number, or SphygmoCor radial|aortic|"
                          "radial-avg|aortic-avg"},
    {IO_RATE, "rate", 0, "HZ", "sampling rate of a file without a time column"},
    {IO_TIME_COL, "time-col", 0, "COL", "CSV time column, by name or 1-based number"},
    {IO_PRESSURE_COL, "pressure-col", 0, "COL", "CSV pressure column, by name or number"},
    {IO_FROM, "from", 0, "TIME", "start of the window from the record start: seconds or hh:mm:ss"},
    {IO_TO, "to", 0, "TIME", "end of the window: seconds or hh:mm:ss"},
    {IO_BEAT_OUT, "beat-out", 0, "FILE.csv", "write the representative beat (time_s,pressure_mmHg)"},
{IO_QUIET, "quiet", 'q', NULL, "nothing on stderr but errors (always so here: the report lists the warnings)"},
    CLI_OPT_END};

static int run_inspect(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_inspect = {
    "inspect", "read a recording: format, beats, pulse indices, warnings",
    "FILE [OPTIONS]",
    "Reads FILE (CSV/TSV, SphygmoCor *_pwa.txt or summary export, PhysioNet\n"
    "WFDB .hea/.dat), validates it, detects the beats (intersecting-tangent\n"
    "foot), rejects ectopic beats (length outside 0.6-1.5 x median), averages\n"
    "the rest into one beat and prints its indices (SBP, DBP, PP, MAP, HR,\n"
    "notch, ED, P1, P2, AP, AIx, AIx@75). Exit 3 on invalid input.",
    inspect_opts, handle, run_inspect};

/* Options of one run. */
struct inspect_args {
  struct pf_read_opts ro;  /* reader options */
  int json;                /* --format json */
  const char *beat_out;    /* --beat-out */
  int quiet;               /* -q */
};

/* Parses a time option ("2", "500ms") into *out seconds. */
static int time_opt(const char *name, const char *arg, double *out) {
  if (cli_parse_record_time(arg, out) != 0)
    return cli_usage_error(&cmd_inspect, "--%s needs a time >= 0 (seconds or hh:mm:ss), got "
                           "'%s'", name, arg);
  return 0;
}

/* --format: the output format; an input format name, as it used to be
 * taken here, is taken with a warning for one version. */
static int format_opt(struct inspect_args *a, const char *arg) {
  enum pf_input_format f;
  if (strcmp(arg, "json") == 0) a->json = 1;
  else if (strcmp(arg, "table") == 0) a->json = 0;
  else if (pf_input_format_parse(arg, &f) == 0 || strcmp(arg, "sphygmocor") == 0) {
    cli_warn_renamed(&cmd_inspect, "--format FMT for the input format", "--input-format FMT");
    return cli_input_format(&cmd_inspect, arg, &a->ro.format);
  } else
    return cli_usage_error(&cmd_inspect, "--format is table or json, not '%s' (the input "
                           "format is --input-format)", arg);
  return 0;
}

static int handle(void *user, int id, const char *arg) {
  struct inspect_args *a = user;
  switch ((enum inspect_opt)id) {
    case IO_FORMAT: return format_opt(a, arg);
    case IO_INPUT_FORMAT: return cli_input_format(&cmd_inspect, arg, &a->ro.format);
    case IO_SIGNAL: a->ro.signal = arg; return 0;
    case IO_TIME_COL: a->ro.time_col = arg; return 0;
    case IO_PRESSURE_COL: a->ro.pressure_col = arg; return 0;
    case IO_BEAT_OUT: a->beat_out = arg; return 0;
    case IO_QUIET: a->quiet = 1; return 0;
    case IO_FROM: return time_opt("from", arg, &a->ro.from_s);
    case IO_TO: return time_opt("to", arg, &a->ro.to_s);
    case IO_RATE: {
      char *end = NULL;
      a->ro.rate_hz = strtod(arg, &end);
      if (end == arg || *end != '\0' || !(a->ro.rate_hz > 0) || !isfinite(a->ro.rate_hz))
        return cli_usage_error(&cmd_inspect, "--rate needs a rate in Hz > 0, got '%s'", arg);
      return 0;
    }
  }
  return CLI_OPT_UNHANDLED;
}

/* ---- table ---------------------------------------------------------- */

static void table_report(FILE *f, const char *path, const struct pf_input_report *r) {
  fprintf(f, "%-14s %s\n%-14s %s\n", "file", path, "format",
          pf_input_format_name(r->format));
  fprintf(f, "%-14s %s\n", "signal", r->signal[0] ? r->signal : "-");
  fprintf(f, "%-14s %.6g Hz%s\n", "rate", r->rate_hz,
          r->resampled ? " (resampled from jittered times)" : "");
  fprintf(f, "%-14s %.3f s (%zu samples)\n", "duration", r->duration_s, r->n_samples);
  if (r->continuous) {
    fprintf(f, "%-14s found %d, used %d, rejected %d (ensemble average at the foot)\n",
            "beats", r->beats_found, r->beats_used, r->beats_rejected);
    fprintf(f, "%-14s median %.3f s, mean %.3f s, SD %.1f ms\n", "beat length",
            r->period_median_s, r->period_mean_s, 1e3 * r->period_sd_s);
    fprintf(f, "%-14s SBP SD %.2f mmHg, DBP SD %.2f mmHg, RMS beat - mean %.2f mmHg\n",
            "variability", r->sbp_sd_mmhg, r->dbp_sd_mmhg, r->rms_residual_mmhg);
  } else {
    fprintf(f, "%-14s single beat, used as it is (%.3f s)\n", "beats", r->period_mean_s);
  }
}

static void table_indices(FILE *f, const struct pf_indices *ix) {
  fprintf(f, "\nindices of the representative beat:\n");
  for (int i = 0; i < PF_IDX_COUNT; i++) {
    const struct pf_index_info *in = pf_index_info(i);
    if (ix->missing[i])
      fprintf(f, "  %-9s %10s  (%s)\n", in->label, "missing", ix->missing[i]);
    else
      fprintf(f, "  %-9s %10.2f  %s\n", in->label, pf_index_value(ix, i) * in->scale,
              in->unit);
  }
}

static void table_warnings(FILE *f, const struct pf_input_report *r) {
  fprintf(f, "\nwarnings: %s\n", r->n_warnings ? "" : "none");
  for (int i = 0; i < r->n_warnings; i++) fprintf(f, "  %s\n", r->warning[i]);
}

/* ---- json ----------------------------------------------------------- */

static enum pf_status json_report(struct pf_json *j, const char *path,
                                  const struct pf_input_report *r) {
  enum pf_status st = pf_json_add_string(j, "file", path);
  if (st == PF_OK) st = pf_json_add_string(j, "format", pf_input_format_name(r->format));
  if (st == PF_OK) st = pf_json_add_string(j, "signal", r->signal);
  if (st == PF_OK) st = pf_json_add_number(j, "rate_Hz", r->rate_hz);
  if (st == PF_OK) st = pf_json_add_number(j, "duration_s", r->duration_s);
  if (st == PF_OK) st = pf_json_add_number(j, "n_samples", (double)r->n_samples);
  if (st == PF_OK) st = pf_json_add_bool(j, "resampled", r->resampled);
  if (st == PF_OK) st = pf_json_add_bool(j, "continuous", r->continuous);
  if (st == PF_OK) st = pf_json_add_number(j, "beats_found", r->beats_found);
  if (st == PF_OK) st = pf_json_add_number(j, "beats_used", r->beats_used);
  if (st == PF_OK) st = pf_json_add_number(j, "beats_rejected", r->beats_rejected);
  if (st == PF_OK) st = pf_json_add_number(j, "period_median_s", r->period_median_s);
  if (st == PF_OK) st = pf_json_add_number(j, "period_mean_s", r->period_mean_s);
  if (st == PF_OK) st = pf_json_add_number(j, "period_sd_s", r->period_sd_s);
  if (st == PF_OK) st = pf_json_add_number(j, "sbp_sd_mmHg", r->sbp_sd_mmhg);
  if (st == PF_OK) st = pf_json_add_number(j, "dbp_sd_mmHg", r->dbp_sd_mmhg);
  if (st == PF_OK) st = pf_json_add_number(j, "rms_residual_mmHg", r->rms_residual_mmhg);
  return st;
}

static enum pf_status json_indices(struct pf_json *j, const struct pf_indices *ix) {
  struct pf_json *o = pf_json_object();
  if (o == NULL) return PF_ERR_NOMEM;
  enum pf_status st = PF_OK;
  for (int i = 0; i < PF_IDX_COUNT && st == PF_OK; i++) {
    const struct pf_index_info *in = pf_index_info(i);
    double v = pf_index_value(ix, i) * in->scale;
    st = pf_json_add_number_or_reason(o, in->key, ix->missing[i] ? NAN : v,
                                      ix->missing[i]);
  }
  if (st == PF_OK) return pf_json_add(j, "indices", o);
  pf_json_free(o);
  return st;
}

static enum pf_status json_warnings(struct pf_json *j, const struct pf_input_report *r) {
  struct pf_json *a = pf_json_array();
  if (a == NULL) return PF_ERR_NOMEM;
  enum pf_status st = PF_OK;
  for (int i = 0; i < r->n_warnings && st == PF_OK; i++)
    st = pf_json_add_string(a, NULL, r->warning[i]);
  if (st == PF_OK) st = pf_json_add(j, "warnings", a);
  else pf_json_free(a);
  if (st == PF_OK) st = pf_json_add_bool(j, "not_systemic", (r->warnings & PF_WARN_NOT_SYSTEMIC) != 0);
  return st;
}

static int print_json(const char *path, const struct pf_input_report *r,
                      const struct pf_indices *ix) {
  struct pf_json *j = pf_json_object();
  enum pf_status st = j ? json_report(j, path, r) : PF_ERR_NOMEM;
  if (st == PF_OK) st = json_indices(j, ix);
  if (st == PF_OK) st = json_warnings(j, r);
  if (st == PF_OK) st = pf_json_write(j, stdout);
  pf_json_free(j);
  return st == PF_OK ? CLI_EXIT_OK : cli_fail(st, NULL);
}

/* ---- summary export -------------------------------------------------- */

/* Prints a number or "-" when NaN. */
static void num(FILE *f, double v, const char *fmt) {
  if (isnan(v)) fprintf(f, " %7s", "-");
  else fprintf(f, fmt, v);
}

static int summary_table(const char *path, const struct pf_summary *s) {
  printf("%-14s %s\n%-14s %s\n%-14s %zu\n\n", "file", path, "format",
         "sphygmocor-summary", "rows", s->n_rows);
  printf("%-5s %-14s %-19s %7s %7s %7s %7s %7s %7s %7s\n", "line", "patient",
         "date", "SP", "DP", "MP", "HR", "ED_ms", "AIx%", "AIx75%");
  for (size_t i = 0; i < s->n_rows; i++) {
    const struct pf_summary_row *r = &s->row[i];
    printf("%-5ld %-14.14s %-19.19s", r->line, r->patient_id[0] ? r->patient_id : "-",
           r->date_time[0] ? r->date_time : "-");
    num(stdout, r->sp_mmhg, " %7.1f");
    num(stdout, r->dp_mmhg, " %7.1f");
    num(stdout, r->mp_mmhg, " %7.1f");
    num(stdout, r->hr_bpm, " %7.1f");
    num(stdout, r->ed_ms, " %7.0f");
    num(stdout, r->aix_pct, " %7.1f");
    num(stdout, r->aix75_pct, " %7.1f");
    putchar('\n');
  }
  return CLI_EXIT_OK;
}

static enum pf_status summary_row_json(struct pf_json *a, const struct pf_summary_row *r) {
  struct pf_json *o = pf_json_object();
  if (o == NULL) return PF_ERR_NOMEM;
  enum pf_status st = pf_json_add_number(o, "line", (double)r->line);
  if (st == PF_OK) st = pf_json_add_string(o, "patient_id", r->patient_id);
  if (st == PF_OK) st = pf_json_add_string(o, "date_time", r->date_time);
  if (st == PF_OK) st = pf_json_add_number(o, "sp_mmHg", r->sp_mmhg);
  if (st == PF_OK) st = pf_json_add_number(o, "dp_mmHg", r->dp_mmhg);
  if (st == PF_OK) st = pf_json_add_number(o, "mp_mmHg", r->mp_mmhg);
  if (st == PF_OK) st = pf_json_add_number(o, "hr_per_min", r->hr_bpm);
  if (st == PF_OK) st = pf_json_add_number(o, "ed_ms", r->ed_ms);
  if (st == PF_OK) st = pf_json_add_number(o, "aix_pct", r->aix_pct);
  if (st == PF_OK) st = pf_json_add_number(o, "aix75_pct", r->aix75_pct);
  if (st == PF_OK) st = pf_json_add_number(o, "ap_mmHg", r->ap_mmhg);
  if (st == PF_OK) st = pf_json_add_number(o, "c_sp_mmHg", r->c_sp_mmhg);
  if (st == PF_OK) st = pf_json_add_number(o, "c_dp_mmHg", r->c_dp_mmhg);
  if (st == PF_OK) st = pf_json_add_number(o, "c_pp_mmHg", r->c_pp_mmhg);
  if (st == PF_OK) return pf_json_add(a, NULL, o);
  pf_json_free(o);
  return st;
}

static int summary_json(const char *path, const struct pf_summary *s) {
  struct pf_json *j = pf_json_object(), *a = pf_json_array();
  enum pf_status st = j && a ? pf_json_add_string(j, "file", path) : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_json_add_string(j, "format", "sphygmocor-summary");
  for (size_t i = 0; i < s->n_rows && st == PF_OK; i++)
    st = summary_row_json(a, &s->row[i]);
  if (st == PF_OK) {
    st = pf_json_add(j, "rows", a);
    a = NULL;
  }
  if (st == PF_OK) st = pf_json_write(j, stdout);
  pf_json_free(a);
  pf_json_free(j);
  return st == PF_OK ? CLI_EXIT_OK : cli_fail(st, NULL);
}

/* path is read; shown names it in the report ("-" for standard input). */
static int inspect_summary(const struct inspect_args *a, const char *path, const char *shown) {
  if (a->beat_out != NULL)
    return cli_usage_error(&cmd_inspect, "--beat-out: a summary export has no waveform");
  struct pf_summary *s = NULL;
  struct pf_error err = {0};
  enum pf_status st = pf_summary_read(path, &s, &err);
  if (st != PF_OK) return cli_fail(st, &err);
  int r = a->json ? summary_json(shown, s) : summary_table(shown, s);
  pf_summary_free(s);
  return r;
}

/* ---- run ------------------------------------------------------------ */

static int inspect_wave(const struct inspect_args *a, const char *path, const char *shown) {
  struct pf_beat *b = NULL;
  struct pf_input_report rep;
  struct pf_error err = {0};
  enum pf_status st = pf_beat_read(path, &a->ro, &b, &rep, &err);
  if (st != PF_OK) return cli_fail(st, &err);
  struct pf_indices ix;
  pf_indices_compute(b, &ix, NULL);
  if (a->beat_out != NULL) st = pf_beat_write_csv(b, a->beat_out, &err);
  pf_beat_free(b);
  if (st != PF_OK) {
    cli_fail(st, &err);
    return CLI_EXIT_RUNTIME;
  }
  /* The warnings are printed once, in the report (not on stderr too). */
  if (a->json) return print_json(shown, &rep, &ix);
  table_report(stdout, shown, &rep);
  table_indices(stdout, &ix);
  table_warnings(stdout, &rep);
  return CLI_EXIT_OK;
}

static int run_inspect(int argc, char **argv) {
  struct inspect_args a;
  memset(&a, 0, sizeof a);
  pf_read_opts_init(&a.ro);
  int first, r = cli_parse(&cmd_inspect, argc, argv, &a, &first);
  if (r >= 0) return r;
  if (argc - first != 1)
    return cli_usage_error(&cmd_inspect, "expected one recording, got %d", argc - first);
  const char *path = argv[first];
  if (a.ro.to_s > 0 && a.ro.to_s <= a.ro.from_s)
    return cli_usage_error(&cmd_inspect, "--to must be after --from");
  if (a.beat_out != NULL && pf_same_file(a.beat_out, path))
    return cli_usage_error(&cmd_inspect, "--beat-out %s would overwrite the input",
                           a.beat_out);
  if ((r = cli_check_recording(path)) != 0) return r;
  char stdin_path[4200] = "";
  if (strcmp(path, "-") == 0) { /* standard input: read once, into a temporary file */
    if ((r = cli_stdin_file(stdin_path, sizeof stdin_path)) != 0) return r;
    path = stdin_path;
  }
  enum pf_input_format f = a.ro.format;
  struct pf_error err = {0};
  if (f == PF_FMT_AUTO && pf_input_detect(path, &f, &err) != PF_OK) r = cli_fail(PF_ERR_IO, &err);
  else if (f == PF_FMT_SPHYGMOCOR_SUMMARY) r = inspect_summary(&a, path, argv[first]);
  else r = inspect_wave(&a, path, argv[first]);
  if (stdin_path[0] != '\0') cli_stdin_release(stdin_path);
  return r;
}
