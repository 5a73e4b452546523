/* params_ini.c: the inih adapter. Reads a parameter file's INI syntax with
 * inih and fills a struct pf_params through pf_param_parse. The only file
 * that includes <ini.h>. Line numbers come from a reader wrapper that counts
 * the lines inih asks for, so every message can name FILE:LINE. */
#include <ctype.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include <ini.h>

#include "base/textfile.h"
#include "pulsefit/params.h"

/* Where a section of the file lives in the output. */
struct section {
  enum pf_section_kind kind;   /* site, solitary or term */
  int index;                   /* index among sites/terms (0 for solitary) */
  char header[PF_NAME_MAX + 8];/* "site radial", as inih reports it */
  int line;                    /* line of the header */
  unsigned long seen;          /* bit k set when key k was given */
  int site_line;               /* term: line of its `site =` key, 0 if none */
  char site[PF_NAME_MAX];      /* term: the site it names */
};

/* State shared by the reader and the handler. */
struct parse {
  FILE *file;                  /* source when reading a file */
  const char *text;            /* source cursor when reading a string */
  long line;                   /* line inih is working on */
  int failed;                  /* 1 after the first error */
  enum pf_status status;       /* status of the first error */
  struct pf_params *out;       /* result */
  struct pf_error *err;        /* where the first error goes */
  int n_sec;                   /* sections seen */
  struct section sec[PF_MAX_SITES + PF_MAX_TERMS + 1]; /* in file order */
};

/* Records the first error at the current line. */
static int fail(struct parse *ps, enum pf_status st, const char *key,
                const char *msg) {
  if (ps->failed) return 0;
  ps->failed = 1;
  ps->status = st;
  pf_error_set(ps->err, st, ps->out->file, ps->line, "%s", msg);
  if (ps->err && key) snprintf(ps->err->key, sizeof ps->err->key, "%s", key);
  return 0;
}

/* 1 when s is a usable site or term name. */
static int valid_name(const char *s) {
  if (*s == '\0' || strlen(s) >= PF_NAME_MAX) return 0;
  for (; *s; s++)
    if (!isalnum((unsigned char)*s) && *s != '_' && *s != '-') return 0;
  return 1;
}

/* 1 when a site or term is already called name. */
static int name_taken(const struct parse *ps, const char *name) {
  for (int i = 0; i < ps->n_sec; i++) {
    const char *h = ps->sec[i].header;
    const char *sp = strchr(h, ' ');
    if (sp && strcmp(sp + 1, name) == 0) return 1;
  }
  return strcmp(name, "solitary") == 0;
}

/* Registers the section header in line (already trimmed, starts with '['). */
static void add_section(struct parse *ps, char *line) {
  char *close = strchr(line, ']');
  char msg[160];
  if (close == NULL) return; /* inih reports the syntax error */
  *close = '\0';
  const char *h = line + 1;
  for (int i = 0; i < ps->n_sec; i++)
    if (strcmp(ps->sec[i].header, h) == 0) {
      snprintf(msg, sizeof msg, "duplicate section [%s] (first at line %d)", h,
               ps->sec[i].line);
      fail(ps, PF_ERR_PARSE, NULL, msg);
      return;
    }
  struct section s = {.line = (int)ps->line};
  snprintf(s.header, sizeof s.header, "%s", h);
  struct pf_params *p = ps->out;
  if (strcmp(h, "solitary") == 0) {
    s.kind = PF_SEC_SOLITARY;
  } else if (strncmp(h, "site ", 5) == 0 || strncmp(h, "term ", 5) == 0) {
    const char *name = h + 5;
    int is_site = h[1] == 'i';
    if (!valid_name(name) || name_taken(ps, name)) {
      snprintf(msg, sizeof msg,
               "bad or reused name in [%s] (letters, digits, _ and -; unique)", h);
      fail(ps, PF_ERR_PARSE, NULL, msg);
      return;
    }
    if ((is_site && p->n_sites == PF_MAX_SITES) ||
        (!is_site && p->n_terms == PF_MAX_TERMS)) {
      snprintf(msg, sizeof msg, "too many %s sections (at most %d)",
               is_site ? "site" : "term", is_site ? PF_MAX_SITES : PF_MAX_TERMS);
      fail(ps, PF_ERR_PARSE, NULL, msg);
      return;
    }
    s.kind = is_site ? PF_SEC_SITE : PF_SEC_TERM;
    s.index = is_site ? p->n_sites++ : p->n_terms++;
    if (is_site) {
      snprintf(p->site[s.index].name, PF_NAME_MAX, "%s", name);
      p->site[s.index].line = s.line;
    } else {
      snprintf(p->term[s.index].name, PF_NAME_MAX, "%s", name);
      p->term[s.index].line = s.line;
    }
  } else {
    snprintf(msg, sizeof msg,
             "unknown section [%s] (expected [site NAME], [solitary] or [term NAME])",
             h);
    fail(ps, PF_ERR_PARSE, NULL, msg);
    return;
  }
  if (s.kind == PF_SEC_SOLITARY) p->sol.line = s.line;
  ps->sec[ps->n_sec++] = s;
}

/* Looks at a raw line before inih does: counts it, finds section headers. */
static void see_line(struct parse *ps, const char *raw, size_t len, int eof) {
  char msg[96];
  ps->line++;
  if (len > 0 && raw[len - 1] != '\n' && !eof) {
    snprintf(msg, sizeof msg, "line is longer than %d characters", INI_MAX_LINE - 2);
    fail(ps, PF_ERR_PARSE, NULL, msg);
    return;
  }
  char buf[INI_MAX_LINE + 1];
  snprintf(buf, sizeof buf, "%s", raw);
  char *s = buf;
  if (ps->line == 1 && (unsigned char)s[0] == 0xEF &&
      (unsigned char)s[1] == 0xBB && (unsigned char)s[2] == 0xBF)
    s += 3;
  while (isspace((unsigned char)*s)) s++;
  if (*s == '[' && !ps->failed) add_section(ps, s);
}

static char *read_file_line(char *str, int num, void *stream) {
  struct parse *ps = stream;
  char *r = fgets(str, num, ps->file);
  if (r != NULL) see_line(ps, str, strlen(str), feof(ps->file));
  return r;
}

static char *read_text_line(char *str, int num, void *stream) {
  struct parse *ps = stream;
  if (*ps->text == '\0') return NULL;
  size_t n = 0;
  while (n + 1 < (size_t)num && ps->text[n] != '\0') {
    if (ps->text[n++] == '\n') break;
  }
  memcpy(str, ps->text, n);
  str[n] = '\0';
  ps->text += n;
  see_line(ps, str, n, *ps->text == '\0');
  return str;
}

/* The section record inih's section string refers to. */
static struct section *find_section(struct parse *ps, const char *header) {
  for (int i = 0; i < ps->n_sec; i++)
    if (strcmp(ps->sec[i].header, header) == 0) return &ps->sec[i];
  return NULL;
}

/* inih handler: one `name = value` line. */
static int handle(void *user, const char *section, const char *name,
                  const char *value) {
  struct parse *ps = user;
  char msg[2 * PF_ERROR_TEXT_MAX];
  if (ps->failed) return 1;
  struct section *s = find_section(ps, section);
  if (s == NULL) {
    snprintf(msg, sizeof msg, "key '%s' outside a known section", name);
    return fail(ps, PF_ERR_PARSE, name, msg);
  }
  if (s->kind == PF_SEC_TERM && strcmp(name, "site") == 0) {
    if (s->site_line)
      return fail(ps, PF_ERR_PARSE, "site", "duplicate key 'site'");
    if (!valid_name(value))
      return fail(ps, PF_ERR_PARSE, "site", "site must name a [site NAME] section");
    snprintf(s->site, sizeof s->site, "%s", value);
    s->site_line = (int)ps->line;
    return 1;
  }
  int n;
  const struct pf_key_info *keys = pf_params_keys(s->kind, &n);
  int k = 0;
  while (k < n && strcmp(keys[k].name, name) != 0) k++;
  if (k == n) {
    snprintf(msg, sizeof msg, "unknown key '%s' in [%s]", name, section);
    return fail(ps, PF_ERR_PARSE, name, msg);
  }
  if (s->seen & (1UL << k)) {
    snprintf(msg, sizeof msg, "duplicate key '%s' in [%s]", name, section);
    return fail(ps, PF_ERR_PARSE, name, msg);
  }
  s->seen |= 1UL << k;
  struct pf_param *dst = s->kind == PF_SEC_SITE   ? &ps->out->site[s->index].p[k]
                         : s->kind == PF_SEC_TERM ? &ps->out->term[s->index].p[k]
                                                  : &ps->out->sol.p[k];
  struct pf_error e = {0};
  enum pf_status st = pf_param_parse(&keys[k], value, dst, &e);
  if (st != PF_OK) {
    snprintf(msg, sizeof msg, "[%s] %s", section, e.msg);
    return fail(ps, st, name, msg);
  }
  dst->line = (int)ps->line;
  return 1;
}

/* After parsing: every key given, every term tied to a site. */
static enum pf_status finish(struct parse *ps) {
  struct pf_params *p = ps->out;
  int have_sol = 0;
  for (int i = 0; i < ps->n_sec; i++) {
    struct section *s = &ps->sec[i];
    int n;
    const struct pf_key_info *keys = pf_params_keys(s->kind, &n);
    for (int k = 0; k < n; k++)
      if (!(s->seen & (1UL << k))) {
        if (ps->err) snprintf(ps->err->key, sizeof ps->err->key, "%s", keys[k].name);
        return pf_error_set(ps->err, PF_ERR_PARSE, p->file, s->line,
                            "missing required key '%s' in [%s]", keys[k].name,
                            s->header);
      }
    if (s->kind == PF_SEC_SOLITARY) have_sol = 1;
    if (s->kind != PF_SEC_TERM) continue;
    struct pf_term *t = &p->term[s->index];
    if (s->site_line) {
      t->site = pf_params_site_index(p, s->site);
      if (t->site < 0)
        return pf_error_set(ps->err, PF_ERR_PARSE, p->file, s->site_line,
                            "[%s] names site '%s', which has no [site %s] section",
                            s->header, s->site, s->site);
    } else if (p->n_sites == 1) {
      t->site = 0;
    } else {
      return pf_error_set(ps->err, PF_ERR_PARSE, p->file, s->line,
                          "[%s] needs 'site = NAME': the file has %d sites",
                          s->header, p->n_sites);
    }
  }
  if (!have_sol)
    return pf_error_set(ps->err, PF_ERR_PARSE, p->file, 0, "no [solitary] section");
  return pf_params_validate(p, ps->err);
}

/* Runs inih over the prepared source and maps its result. */
static enum pf_status run(struct parse *ps, ini_reader reader) {
  int r = ini_parse_stream(reader, ps, handle, ps);
  if (ps->failed) return ps->status;
  if (r == -2) return pf_error_set(ps->err, PF_ERR_NOMEM, ps->out->file, 0, "out of memory");
  if (r > 0)
    return pf_error_set(ps->err, PF_ERR_PARSE, ps->out->file, r,
                        "expected 'key = value', '[section]' or a comment");
  return finish(ps);
}

/* Prepares an empty result and parse state. */
static void init(struct parse *ps, struct pf_params *out, const char *name,
                 struct pf_error *err) {
  memset(ps, 0, sizeof *ps);
  memset(out, 0, sizeof *out);
  snprintf(out->file, sizeof out->file, "%s", name);
  ps->out = out;
  ps->err = err;
  pf_error_clear(err);
}

/* 1 when path ends in ext (any case). */
static int has_ext(const char *path, const char *ext) {
  size_t n = strlen(path), m = strlen(ext);
  if (n < m) return 0;
  for (size_t i = 0; i < m; i++)
    if (tolower((unsigned char)path[n - m + i]) != ext[i]) return 0;
  return 1;
}

enum pf_status pf_params_read_file(const char *path, struct pf_params *out,
                                   struct pf_error *err) {
  struct parse ps;
  init(&ps, out, path, err);
  struct stat sb;
  if (stat(path, &sb) == 0 && S_ISDIR(sb.st_mode))
    return pf_error_set(err, PF_ERR_IO, path, 0, "is a folder, not a parameter file (the "
                        "presets are in fits/: aorta.ini, radial.ini, pair.ini)");
  ps.file = fopen(path, "r");
  if (ps.file == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open parameter file");
  enum pf_status st = pf_text_check(ps.file, path, "not a parameter file", err);
  if (st == PF_OK) st = run(&ps, read_file_line);
  fclose(ps.file);
  /* A recording where a parameter file belongs: say so, not its first
   * line's syntax. */
  const char *rec[] = {".csv", ".tsv", ".txt", ".hea", ".dat"};
  int recording = 0;
  for (size_t i = 0; i < sizeof rec / sizeof rec[0]; i++) recording |= has_ext(path, rec[i]);
  if (st == PF_ERR_PARSE && recording && err != NULL && err->line <= 1)
    pf_error_set(err, st, path, 0, "is a recording, not a parameter file: give the recording as "
                 "an argument and a parameter file (e.g. fits/aorta.ini) as --params");
  return st;
}

enum pf_status pf_params_read_string(const char *text, const char *name,
                                     struct pf_params *out,
                                     struct pf_error *err) {
  struct parse ps;
  init(&ps, out, name, err);
  ps.text = text;
  return run(&ps, read_text_line);
}
