/* recover_table.c: `pulsefit recover --random N --terms K [--pair]`: runs
 * the random recovery benchmark of include/pulsefit/recover.h and prints
 * its tables. Both tables are lists of columns (CLASS_COLS, PARAM_COLS):
 * a new measure is one more entry there. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/util.h"
#include "cli.h"
#include "recover_table.h"

/* One column of the class table: a header and a cell over all cases. */
struct class_col {
  const char *head;
  int width;
  void (*cell)(const struct pf_recover_case *c, int n, char *buf, size_t size);
  int site_col;   /* 1: computed from the sites' sets and u_c alone (also for single-site fits) */
};

/* One column of the parameter table: a cell over parameter k of all cases. */
struct param_col {
  const char *head;
  int width;
  void (*cell)(const struct pf_recover_case *c, int n, int k, char *buf, size_t size);
};

static void share(int hit, int of, char *buf, size_t size) {
  if (of == 0) snprintf(buf, size, "-");
  else snprintf(buf, size, "%d/%d (%.0f%%)", hit, of, 100.0 * hit / of);
}

/* The median of v[0..n-1] (base/util.h); sorts v. */
static double median(double *v, int n) { return pf_median(v, (size_t)n); }

static void col_cases(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  (void)c;
  snprintf(buf, size, "%d", n);
}

static void col_optimum(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0;
  for (int i = 0; i < n; i++) hit += c[i].optimum;
  share(hit, n, buf, size);
}

static void col_not_ok(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int nc = 0, failed = 0;
  for (int i = 0; i < n; i++) {
    nc += c[i].status == PF_FIT_NOT_CONVERGED;
    failed += c[i].status == PF_FIT_FAILED;
  }
  snprintf(buf, size, "%d/%d", nc, failed);
}

/* --terms-auto: the cases whose lowest BIC kept the truth's term count,
 * and how many kept fewer or more. */
static void col_terms(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0, fewer = 0, more = 0;
  for (int i = 0; i < n; i++) {
    if (!c[i].terms_auto) continue;
    of++;
    hit += c[i].terms_found == c[i].terms_truth;
    fewer += c[i].terms_found < c[i].terms_truth;
    more += c[i].terms_found > c[i].terms_truth;
  }
  if (of == 0) {
    snprintf(buf, size, "-");
    return;
  }
  char sh[48];
  share(hit, of, sh, sizeof sh);
  snprintf(buf, size, "%s -%d +%d", sh, fewer, more);
}

/* --terms-auto: the cases whose kept fit has a BIC no higher than the
 * truth-started fit's (the choice is then the criterion's, not a search
 * that missed), and of those the ones that kept the truth's count. */
static void col_bic(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int le = 0, right = 0, of = 0;
  for (int i = 0; i < n; i++) {
    if (!c[i].terms_auto) continue;
    of++;
    int ok = c[i].bic_fit <= c[i].bic_ref + 1e-9 * fabs(c[i].bic_ref);
    le += ok;
    right += ok && c[i].terms_found == c[i].terms_truth;
  }
  if (of == 0) snprintf(buf, size, "-");
  else snprintf(buf, size, "%d/%d, right %d", le, of, right);
}

/* --terms-auto: the right count among the cases whose every drawn term
 * is detectable (recover.h: the truth-started fit's BIC below that of
 * every fit found with fewer terms), and how many cases are. */
static void col_terms_detectable(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0, any = 0;
  for (int i = 0; i < n; i++) {
    if (!c[i].terms_auto) continue;
    any++;
    if (!c[i].detectable) continue;
    of++;
    hit += c[i].terms_found == c[i].terms_truth;
  }
  if (any == 0) snprintf(buf, size, "-");
  else share(hit, of, buf, size);
}

/* --terms-auto: the cases whose own candidate with the truth's count has
 * a sum of squares more than 1% above the truth-started fit's (a miss of
 * the search, not of the criterion), and of those the ones the search
 * cost the count: detectable (BIC would keep K from the truth-started fit:
 * its BIC is below every fewer-term fit's found) and another count kept;
 * the cases with a drawn term whose contribution cannot pay its BIC
 * penalty (term_snr_min < 1). */
static void col_terms_search(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int worse = 0, wrong = 0, weak = 0, any = 0;
  for (int i = 0; i < n; i++) {
    if (!c[i].terms_auto) continue;
    any++;
    int w = !(c[i].ssr_search_k <= 1.01 * c[i].ssr_ref);
    worse += w;
    wrong += w && c[i].terms_found != c[i].terms_truth && c[i].detectable;
    weak += c[i].term_snr_min < 1;
  }
  if (any == 0) snprintf(buf, size, "-");
  else snprintf(buf, size, "%d (%d) / %d", worse, wrong, weak);
}

/* The worst ratio of the fit's sum of squares to the reference's. */
static void col_worst(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  double w = 0;
  for (int i = 0; i < n; i++) w = fmax(w, c[i].ssr_fit / c[i].ssr_ref);
  snprintf(buf, size, isfinite(w) ? "%.3g" : "inf", w);
}

/* Coverage of the Wald 95% intervals, all free parameters pooled. */
static void col_wald_all(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    for (int k = 0; k < c[i].n_param; k++) {
      of++;
      hit += c[i].param[k].ci95_lo <= c[i].truth[k] && c[i].truth[k] <= c[i].param[k].ci95_hi;
    }
  snprintf(buf, size, of ? "%.0f%%" : "-", of ? 100.0 * hit / of : 0.0);
}

/* 1 when parameter k of case c is a site's u_c. */
static int is_u_c(const struct pf_recover_case *c, int k) {
  const char *dot = strrchr(c->param[k].qname, '.');
  return dot != NULL && strcmp(dot + 1, "u_c") == 0;
}

static void col_uc_wald(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    for (int k = 0; k < c[i].n_param; k++)
      if (is_u_c(&c[i], k)) {
        of++;
        hit += c[i].param[k].ci95_lo <= c[i].truth[k] && c[i].truth[k] <= c[i].param[k].ci95_hi;
      }
  share(hit, of, buf, size);
}

static void col_uc_profile(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    for (int k = 0; k < c[i].n_param; k++)
      if (is_u_c(&c[i], k)) {
        of++;
        hit += c[i].param[k].profile_lo <= c[i].truth[k] &&
               c[i].truth[k] <= c[i].param[k].profile_hi;
      }
  share(hit, of, buf, size);
}

/* Coverage of u_c's 95% set (any of its intervals holds the truth); a
 * site without a set counts as not covered. */
static void col_uc_set(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    for (int d = 0; d < c[i].n_sites; d++) {
      const struct pf_fit_site *s = &c[i].site[d];
      int in = 0;
      for (int k = 0; k < s->u_c_n_sets; k++)
        in |= s->u_c_set[k][0] <= c[i].u_c_truth[d] && c[i].u_c_truth[d] <= s->u_c_set[k][1];
      of++;
      hit += in;
    }
  share(hit, of, buf, size);
}

/* The verdicts: identified / bounded_below / bounded_above / multimodal /
 * unidentified / not assessed. */
static void col_uc_verdicts(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int k[6] = {0};
  for (int i = 0; i < n; i++)
    for (int d = 0; d < c[i].n_sites; d++) {
      enum pf_uc_ident v = c[i].site[d].u_c_ident;
      k[v == PF_UC_IDENTIFIED ? 0 : v == PF_UC_BOUNDED_BELOW ? 1 : v == PF_UC_BOUNDED_ABOVE ? 2
        : v == PF_UC_MULTIMODAL ? 3 : v == PF_UC_UNIDENTIFIED ? 4 : 5]++;
    }
  snprintf(buf, size, "%d/%d/%d/%d/%d/%d", k[0], k[1], k[2], k[3], k[4], k[5]);
}

/* Coverage of u_c's 95% set among the sites judged identified. */
static void col_uc_set_identified(const struct pf_recover_case *c, int n, char *buf,
                                  size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    for (int d = 0; d < c[i].n_sites; d++) {
      const struct pf_fit_site *s = &c[i].site[d];
      if (s->u_c_ident != PF_UC_IDENTIFIED) continue;
      of++;
      hit += s->u_c_set[0][0] <= c[i].u_c_truth[d] && c[i].u_c_truth[d] <= s->u_c_set[0][1];
    }
  share(hit, of, buf, size);
}

static void col_uc_within5(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    for (int d = 0; d < c[i].n_sites; d++) {
      of++;
      hit += fabs(c[i].u_c_fit[d] - c[i].u_c_truth[d]) <= 0.05 * fabs(c[i].u_c_truth[d]);
    }
  share(hit, of, buf, size);
}

static void col_time(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  double *t = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1)), mx = 0;
  if (t == NULL) {
    snprintf(buf, size, "-");
    return;
  }
  for (int i = 0; i < n; i++) {
    t[i] = c[i].time_s;
    mx = fmax(mx, t[i]);
  }
  snprintf(buf, size, "%.3f/%.2f", median(t, n), mx);
  free(t);
}

/* The cost of u_c's profile in fits: its evaluations over the fit's own
 * (the fit's less every site's profile), per site; median / max. */
static void col_profile_cost(const struct pf_recover_case *c, int n, char *buf, size_t size) {
  double *v = malloc(sizeof(double) * (size_t)(2 * n > 0 ? 2 * n : 1)), mx = 0;
  int m = 0;
  if (v == NULL) {
    snprintf(buf, size, "-");
    return;
  }
  for (int i = 0; i < n; i++) {
    long prof = 0;
    for (int d = 0; d < c[i].n_sites; d++) prof += c[i].site[d].u_c_profile_evals;
    double own = (double)(c[i].evaluations - prof);
    for (int d = 0; d < c[i].n_sites && own > 0; d++)
      if (c[i].site[d].u_c_profile_evals > 0) {
        v[m] = (double)c[i].site[d].u_c_profile_evals / own;
        mx = fmax(mx, v[m++]);
      }
  }
  if (m == 0) snprintf(buf, size, "-");
  else snprintf(buf, size, "%.1f/%.1f", median(v, m), mx);
  free(v);
}

/* The class table, one row per run. */
static const struct class_col CLASS_COLS[] = {
    {"cases", 5, col_cases, 0},
    {"optimum", 13, col_optimum, 0},
    {"worst_ssr_ratio", 15, col_worst, 0},
    {"not_conv/failed", 15, col_not_ok, 0},
    {"wald95_all", 10, col_wald_all, 0},
    {"u_c_wald95", 13, col_uc_wald, 0},
    {"u_c_profile95", 13, col_uc_profile, 0},
    {"u_c_set95", 13, col_uc_set, 1},
    {"u_c_verdicts(I/Bb/Ba/M/U/-)", 27, col_uc_verdicts, 1},
    {"set95_if_identified", 19, col_uc_set_identified, 1},
    {"u_c_within5%", 13, col_uc_within5, 1},
    {"profile_fits_median/max", 23, col_profile_cost, 0},
    {"time_s_median/max", 17, col_time, 0},
    {"terms_right(-fewer,+more)", 25, col_terms, 0},
    {"bic<=ref(right)", 18, col_bic, 0},
    {"right_if_detectable", 19, col_terms_detectable, 0},
    {"K_fit_worse(search_miss)/weak", 29, col_terms_search, 0},
};

static void pcol_wald(const struct pf_recover_case *c, int n, int k, char *buf, size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    if (k < c[i].n_param) {
      of++;
      hit += c[i].param[k].ci95_lo <= c[i].truth[k] && c[i].truth[k] <= c[i].param[k].ci95_hi;
    }
  share(hit, of, buf, size);
}

static void pcol_profile(const struct pf_recover_case *c, int n, int k, char *buf,
                         size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    if (k < c[i].n_param && !isnan(c[i].param[k].profile_lo)) {
      of++;
      hit += c[i].param[k].profile_lo <= c[i].truth[k] &&
             c[i].truth[k] <= c[i].param[k].profile_hi;
    }
  share(hit, of, buf, size);
}

static void pcol_within5(const struct pf_recover_case *c, int n, int k, char *buf,
                         size_t size) {
  int hit = 0, of = 0;
  for (int i = 0; i < n; i++)
    if (k < c[i].n_param) {
      of++;
      hit += fabs(c[i].param[k].value - c[i].truth[k]) <= 0.05 * fabs(c[i].truth[k]);
    }
  share(hit, of, buf, size);
}

/* The median |relative error| of parameter k. */
static void pcol_relerr(const struct pf_recover_case *c, int n, int k, char *buf, size_t size) {
  double *e = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
  int m = 0;
  if (e == NULL) {
    snprintf(buf, size, "-");
    return;
  }
  for (int i = 0; i < n; i++)
    if (k < c[i].n_param && c[i].truth[k] != 0)
      e[m++] = fabs(c[i].param[k].value / c[i].truth[k] - 1);
  snprintf(buf, size, m ? "%.3g" : "-", m ? median(e, m) : 0.0);
  free(e);
}

/* " held (free RMSE X mmHg)" when the fit's search mapped a c, gamma or
 * kappa past its bounds and the fit was held inside them, else "". */
static const char *held_note(const struct pf_recover_case *c) {
  static _Thread_local char buf[64];
  if (!isfinite(c->free_rmse_mmhg)) return "";
  snprintf(buf, sizeof buf, " held (free RMSE %.4g mmHg)", c->free_rmse_mmhg);
  return buf;
}

/* The parameter table, one row per free parameter. */
static const struct param_col PARAM_COLS[] = {
    {"wald95", 13, pcol_wald},
    {"profile95", 13, pcol_profile},
    {"within5%", 13, pcol_within5},
    {"median_rel_err", 14, pcol_relerr},
};

#define N_OF(a) (int)(sizeof(a) / sizeof((a)[0]))

static void print_tables(const struct pf_recover_random_opts *o, const struct pf_recover_case *c,
                         int n) {
  char name[96], cell[64];
  pf_recover_class_name(o, name, sizeof name);
  printf("class: %s; seed %llu; %g Hz, noise %g mmHg", name, o->seed, o->rate_hz,
         o->noise_mmhg);
  if (o->velocity_noise_m_s > 0)
    printf(", velocity channel at %g Hz, noise %g m/s", o->rate_hz, o->velocity_noise_m_s);
  printf("\n");
  printf("%-40s", "class");
  for (int j = 0; j < N_OF(CLASS_COLS); j++) printf(" %*s", CLASS_COLS[j].width, CLASS_COLS[j].head);
  printf("\n%-40s", name);
  for (int j = 0; j < N_OF(CLASS_COLS); j++) {
    CLASS_COLS[j].cell(c, n, cell, sizeof cell);
    printf(" %*s", CLASS_COLS[j].width, cell);
  }
  int single = 0;
  for (int i = 0; i < n; i++) single |= c[i].n_single > 0;
  if (single) { /* the pair's beats, each site fitted alone: its site columns */
    struct pf_recover_case *alone = malloc(sizeof *alone * (size_t)n);
    if (alone != NULL) {
      for (int i = 0; i < n; i++) {
        alone[i] = c[i];
        alone[i].n_sites = c[i].n_single;
        memcpy(alone[i].site, c[i].single_site, sizeof c[i].site);
        memcpy(alone[i].u_c_fit, c[i].u_c_single, sizeof c[i].u_c_fit);
      }
      printf("\n%-40s", "each site fitted alone (same beats)");
      for (int j = 0; j < N_OF(CLASS_COLS); j++) {
        if (CLASS_COLS[j].site_col) CLASS_COLS[j].cell(alone, n, cell, sizeof cell);
        else snprintf(cell, sizeof cell, "-");
        printf(" %*s", CLASS_COLS[j].width, cell);
      }
      free(alone);
    }
  }
  printf("\n\n%-20s", "parameter");
  for (int j = 0; j < N_OF(PARAM_COLS); j++) printf(" %*s", PARAM_COLS[j].width, PARAM_COLS[j].head);
  printf("\n");
  int np = 0;
  for (int i = 0; i < n; i++) np = c[i].n_param > np ? c[i].n_param : np;
  for (int k = 0; k < np; k++) {
    const char *q = "?";
    for (int i = 0; i < n; i++)
      if (k < c[i].n_param) {
        q = c[i].param[k].qname;
        break;
      }
    printf("%-20s", q);
    for (int j = 0; j < N_OF(PARAM_COLS); j++) {
      PARAM_COLS[j].cell(c, n, k, cell, sizeof cell);
      printf(" %*s", PARAM_COLS[j].width, cell);
    }
    printf("\n");
  }
}

int recover_random_main(const struct pf_recover_random_opts *o, int n, int show_cases) {
  struct pf_recover_case *c = calloc((size_t)(n > 0 ? n : 1), sizeof *c);
  if (c == NULL) {
    cli_error("out of memory");
    return CLI_EXIT_RUNTIME;
  }
  int rc = CLI_EXIT_OK;
  for (int i = 0; i < n; i++) {
    struct pf_error err = {0};
    enum pf_status st = pf_recover_random_case(o, i, &c[i], &err);
    if (st != PF_OK) {
      rc = cli_fail(st, &err);
      break;
    }
    if (show_cases)
      printf("case %3d: %-9s ssr %.4g ref %.4g ratio %.4f starts_at_best %d confirmed_by %d "
             "runs %d %.3f s%s", i, c[i].optimum ? "optimum" : "missed", c[i].ssr_fit,
             c[i].ssr_ref, c[i].ssr_fit / c[i].ssr_ref, c[i].starts_at_best, c[i].confirmed_by,
             c[i].tries, c[i].time_s, held_note(&c[i]));
    if (show_cases && c[i].terms_auto)
      printf(" terms %d kept %d bic %.2f ref %.2f fewer %.2f %s; K-term search ssr %.4g bic "
             "%.2f; term snr_min %.3g", c[i].terms_truth, c[i].terms_found, c[i].bic_fit,
             c[i].bic_ref, c[i].bic_fewer, c[i].detectable ? "detectable" : "undetectable",
             c[i].ssr_search_k, c[i].bic_search_k, c[i].term_snr_min);
    if (show_cases) printf("\n");
    for (int d = 0; show_cases && d < c[i].n_sites; d++) { /* u_c's set against its truth */
      const struct pf_fit_site *s = &c[i].site[d];
      char set[256] = "";
      size_t len = 0;
      for (int k = 0; k < s->u_c_n_sets && len < sizeof set - 40; k++)
        len += (size_t)snprintf(set + len, sizeof set - len, "%s[%.3g, %.3g]", k ? " " : "",
                                s->u_c_set[k][0], s->u_c_set[k][1]);
      double thr = s->u_c_profile_threshold;
      printf("  site %d: u_c true %.4g fit %.4g set %s %s; PL_min %.4g thr %.4g "
             "PL(true, from truth) %.4g%s; profile %ld evaluations; se at truth %.3g (%.1f%%)\n",
             d, c[i].u_c_truth[d], c[i].u_c_fit[d], len ? set : "-",
             pf_uc_ident_name(s->u_c_ident), s->u_c_profile_ssr_min, thr, c[i].ssr_u_c_truth[d],
             c[i].ssr_u_c_truth[d] <= thr ? " (below thr)" : "", s->u_c_profile_evals,
             c[i].u_c_se_truth[d], 100 * c[i].u_c_se_truth[d] / fabs(c[i].u_c_truth[d]));
      if (s->velocity_n > 0) printf("          velocity RMSE %.4f m/s\n", s->velocity_rmse_m_s);
      if (c[i].n_single > d) {
        const struct pf_fit_site *a = &c[i].single_site[d];
        len = 0;
        for (int k = 0; k < a->u_c_n_sets && len < sizeof set - 40; k++)
          len += (size_t)snprintf(set + len, sizeof set - len, "%s[%.3g, %.3g]", k ? " " : "",
                                  a->u_c_set[k][0], a->u_c_set[k][1]);
        printf("          alone: u_c fit %.4g set %s %s\n", c[i].u_c_single[d], len ? set : "-",
               pf_uc_ident_name(a->u_c_ident));
      }
    }
    if (show_cases) fflush(stdout);
  }
  if (rc == CLI_EXIT_OK) print_tables(o, c, n);
  free(c);
  return rc;
}
