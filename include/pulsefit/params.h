/* params.h: a parameter set of the quasi-lumped model: one or more arterial
 * sites, one shared solitary pulse P_s (Eq. 59) and the flow terms of the
 * eigen-expansion (Eq. 60). Values are SI; each may be marked free for a fit
 * with bounds. The INI file format is documented in docs/formats.md. */
/* Contract: struct pf_params is a plain value (15 KB: keep it static or
 * on the heap, pass it by pointer); the readers fill the caller's struct
 * and allocate nothing. pf_params_find returns a pointer into p. pf_params_keys
 * returns the library's const tables. Reentrant (inih is). Stack: small. */
#ifndef PULSEFIT_PARAMS_H
#define PULSEFIT_PARAMS_H

#include <stdio.h>

#include "pulsefit/status.h"
#include "pulsefit/units.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PF_MAX_SITES 8   /* sites in one parameter file */
#define PF_MAX_TERMS 16  /* flow terms in one parameter file */
#define PF_NAME_MAX 32   /* site and term names, with the NUL */

/* Keys of a [site NAME] section. */
enum pf_site_key {
  PF_SITE_RHO_B,  /* blood density rho_b, kg/m^3 */
  PF_SITE_P_REF,  /* reference pressure P_ref, Pa (Eq. 21) */
  PF_SITE_U_C,    /* mean axial velocity constant u_c, m/s (Eq. 9) */
  PF_SITE_NKEYS
};

/* Keys of the [solitary] section: P_s of Eq. (59). */
enum pf_sol_key {
  PF_SOL_B1,   /* b1, Pa*s */
  PF_SOL_B2,   /* b2, Pa/s */
  PF_SOL_B3,   /* b3, Pa/s^2 */
  PF_SOL_T_S,  /* t_s, s */
  PF_SOL_T0,   /* t0, s */
  PF_SOL_NKEYS
};

/* Keys of a [term NAME] section: one term of Eq. (60), Table 1 columns. */
enum pf_term_key {
  PF_TERM_Q,       /* order q of psi_q (Eq. 29), >= 0 */
  PF_TERM_C,       /* expansion constant c_i (Eq. 60) */
  PF_TERM_KAPPA,   /* kappa = zeta/beta (Eq. 26), > 0 */
  PF_TERM_N,       /* integer n of Eq. (32), >= 1 */
  PF_TERM_SIGMA0,  /* Poisson's ratio sigma_0 (Eq. 39) */
  PF_TERM_GAMMA,   /* wall constant gamma (Eq. 39) */
  PF_TERM_T0,      /* characteristic time t_0, s (Eq. 23) */
  PF_TERM_T_B,     /* blood relaxation time t_b, s (Eq. 3) */
  PF_TERM_L,       /* characteristic length L, m */
  PF_TERM_H,       /* wall thickness h, m */
  PF_TERM_Z,       /* axial position z, m */
  PF_TERM_XI_M,    /* mean radial displacement xi_m, m (Eq. 55) */
  PF_TERM_R0,      /* undeformed radius R_0, m */
  PF_TERM_NKEYS
};

/* Which kind of section a key belongs to. */
enum pf_section_kind { PF_SEC_SITE, PF_SEC_SOLITARY, PF_SEC_TERM };

/* Static description of one key. */
struct pf_key_info {
  const char *name;          /* key as written in the file */
  enum pf_dim dim;           /* physical dimension */
  const char *bare_unit;     /* unit of a number written without one */
  const char *si_unit;       /* SI unit name, for reports */
  int integer;               /* 1 when the value must be an integer */
  double min;                /* lower limit of the domain */
  int min_strict;            /* 1: value > min; 0: value >= min */
  int has_min;               /* 0: no lower limit */
  const char *domain_text;   /* the domain in words, for messages */
};

/* One parameter value. */
struct pf_param {
  double value;   /* SI value */
  int is_free;    /* 1 when marked `fit LO HI` */
  double lo;      /* lower fit bound, SI (valid when is_free) */
  double hi;      /* upper fit bound, SI (valid when is_free) */
  char unit[16];  /* unit as written, "" when bare */
  int line;       /* line in the source file, 0 when not from a file */
};

/* A [site NAME] section. */
struct pf_site {
  char name[PF_NAME_MAX];             /* site name, e.g. "radial" */
  struct pf_param p[PF_SITE_NKEYS];   /* values by enum pf_site_key */
  int line;                           /* line of the section header */
};

/* The [solitary] section. */
struct pf_solitary {
  struct pf_param p[PF_SOL_NKEYS];    /* values by enum pf_sol_key */
  int line;                           /* line of the section header */
};

/* A [term NAME] section. */
struct pf_term {
  char name[PF_NAME_MAX];             /* term name, e.g. "F", "R1" */
  int site;                           /* index into pf_params.site */
  struct pf_param p[PF_TERM_NKEYS];   /* values by enum pf_term_key */
  int line;                           /* line of the section header */
};

/* A whole parameter file. Plain data: copy it with `=`. */
struct pf_params {
  char file[256];                     /* where it was read from */
  int n_sites;                        /* number of sites */
  struct pf_site site[PF_MAX_SITES];  /* sites in file order */
  struct pf_solitary sol;             /* the shared solitary pulse */
  int n_terms;                        /* number of terms */
  struct pf_term term[PF_MAX_TERMS];  /* terms in file order */
};

/* Key descriptions of a section kind; *n receives their count. */
PF_API const struct pf_key_info *pf_params_keys(enum pf_section_kind kind, int *n);

/* Reads and validates an INI parameter file. On failure err names the file,
 * the line and the key. Returns PF_ERR_IO, PF_ERR_PARSE or PF_ERR_INVALID. */
PF_API enum pf_status pf_params_read_file(const char *path, struct pf_params *out,
                                          struct pf_error *err);

/* As pf_params_read_file, from a NUL-terminated string; name is used in
 * messages. */
PF_API enum pf_status pf_params_read_string(const char *text, const char *name,
                                            struct pf_params *out,
                                            struct pf_error *err);

/* Parses one value "NUMBER [UNIT] [fit LO HI]" of the given key into *out.
 * Returns PF_ERR_PARSE or PF_ERR_INVALID with err->msg set (no file/line). */
PF_API enum pf_status pf_param_parse(const struct pf_key_info *key, const char *text,
                                     struct pf_param *out, struct pf_error *err);

/* Checks every value's domain and bounds. Model-level checks (eps_b^2 > 0)
 * are in pf_model_check (model.h). */
PF_API enum pf_status pf_params_validate(const struct pf_params *p,
                                         struct pf_error *err);

/* Finds a parameter by qualified name "SECTION.KEY": a site or term name, or
 * "solitary", then the key (e.g. "radial.u_c", "F.q", "solitary.b2").
 * Returns NULL when there is none; *info (optional) receives its key. */
PF_API struct pf_param *pf_params_find(struct pf_params *p, const char *qname,
                                       const struct pf_key_info **info);

/* Index of the site called name, or -1. */
PF_API int pf_params_site_index(const struct pf_params *p, const char *name);

/* Writes p as an INI file that pf_params_read_file reads back to the same
 * values (each in the unit it was written in, with its `fit LO HI`).
 * Returns PF_ERR_IO when writing fails. */
PF_API enum pf_status pf_params_write(const struct pf_params *p, FILE *f);

/* Formats the value of param in the unit it was written in (or its bare
 * unit) with the shortest text that reads back to the same double. */
PF_API void pf_param_format(const struct pf_key_info *key, const struct pf_param *param,
                            char *buf, int size);

#ifdef __cplusplus
}
#endif

#endif
