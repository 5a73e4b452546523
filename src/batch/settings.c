/* settings.c: the settings text hashed for --resume and the settings of
 * summary.json (settings.h). */
#include <stdio.h>
#include <string.h>

#include "batch/settings.h"
#include "report/plot.h"

/* The settings that change a fit, as text. */
static void settings_text(const struct pf_batch_options *a, char *buf, size_t size) {
  const struct pf_fit_options *o = &a->fit;
  snprintf(buf, size,
           "tool=%s;seed=%lu;starts=%d;local_maxeval=%d;polish=%d/%d;maxeval=%ld;"
           "ftol=%.17g;xtol=%.17g;algorithm=%s;max_omega=%.17g;dense=%d;profile=%d;"
           "resample=%.17g;format=%d;signal=%s;rate=%.17g;plot=%d;staged=%d;tries=%d",
           a->tool_version, o->seed, o->n_starts, o->local_maxeval, o->polish_count,
           o->polish_maxiter, o->maxeval, o->ftol_rel, o->xtol_rel, o->algorithm,
           o->max_omega_rad_s, o->dense_factor, o->profile_u_c, a->resample_hz,
           (int)a->read.format, a->read.signal ? a->read.signal : "", a->read.rate_hz,
           (int)(a->plot_svg ? PF_PLOT_SVG : PF_PLOT_PNG), o->staged, o->tries > 1 ? o->tries : 1);
}

void pf_batch_settings_hash(const struct pf_batch_options *o, char hex[PF_SHA256_HEX]) {
  char text[2048];
  settings_text(o, text, sizeof text);
  pf_sha256_buffer(text, strlen(text), hex);
}

struct pf_json *pf_batch_settings_json(const struct pf_batch_settings_ctx *c) {
  const struct pf_batch_options *a = c->o;
  struct pf_json *j = pf_json_object();
  if (j == NULL) return NULL;
  pf_json_add_string(j, "params", a->params_path);
  pf_json_add_string(j, "params_sha256", c->params_sha);
  if (a->pair_params_path) pf_json_add_string(j, "pair_params", a->pair_params_path);
  if (a->pair_params_path) pf_json_add_string(j, "pair_params_sha256", c->pair_sha);
  pf_json_add_string(j, "settings_sha256", c->settings_sha);
  pf_json_add_number(j, "seed", (double)a->fit.seed);
  pf_json_add_number(j, "tries", a->fit.tries > 1 ? a->fit.tries : 1);
  pf_json_add_number(j, "starts", a->fit.n_starts);
  pf_json_add_number(j, "maxeval", (double)a->fit.maxeval);
  pf_json_add_string(j, "algorithm", a->fit.algorithm);
  pf_json_add_number(j, "max_omega_rad_s", a->fit.max_omega_rad_s);
  pf_json_add_bool(j, "profile_u_c", a->fit.profile_u_c);
  pf_json_add_bool(j, "staged", a->fit.staged);
  pf_json_add_number(j, "resample_hz", a->resample_hz);
  pf_json_add_string(j, "format", pf_input_format_name(a->read.format));
  pf_json_add_string(j, "plot_format", a->plot_svg ? "svg" : "png");
  if (a->pattern) pf_json_add_string(j, "pattern", a->pattern);
  if (c->manifest) pf_json_add_string(j, "manifest", c->manifest);
  pf_json_add_bool(j, "recursive", a->recursive);
  struct pf_json *files = pf_json_array(), *bad = pf_json_array();
  for (size_t i = 0; files && i < c->sums->n_files; i++) pf_json_add_string(files, NULL, c->sums->file[i]);
  for (size_t i = 0; bad && i < c->n_bad && i < PF_BATCH_BAD_KEPT; i++) pf_json_add_string(bad, NULL, c->bad[i]);
  pf_json_add(j, "summary_exports", files);
  pf_json_add_string(j, "summary_exports_sha256", c->sums_sha);
  pf_json_add_number(j, "summary_exports_failed", (double)c->n_bad);
  pf_json_add(j, "summary_errors", bad);
  return j;
}
