/* batch_inputs.c: the inputs of `pulsefit batch`: the recordings under a
 * directory (optionally recursive, narrowed by a glob), aortic-radial pairs
 * named ID_aortic.* / ID_radial.*, or a manifest CSV (id,aorta,radial);
 * each input gets a unique id, and the list is sorted by id. The
 * SphygmoCor summary exports met in the scan are listed, not fitted.
 * Velocity recordings (STEM_u.csv beside STEM.csv; manifest columns
 * SITE.u) go with their pressure recording's input. */
#include <dirent.h>
#include <errno.h>
#include <fnmatch.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "inputs.h"
#include "io/csvio.h"
#include "io/spool.h"
#include "io/hash.h"
#include "pulsefit/waveform.h"

void pf_batch_list_free(struct batch_list *l) {
  for (size_t i = 0; i < l->n; i++) {
    for (int k = 0; k < 2; k++) free(l->item[i].path[k]);
    for (int k = 0; k < l->item[i].n_velocity; k++) free(l->item[i].vpath[k]);
    free(l->item[i].match);
  }
  for (size_t i = 0; i < l->n_summaries; i++) free(l->summary[i]);
  free(l->summary);
  free(l->item);
  *l = (struct batch_list){0};
}

/* Appends an empty item; NULL when out of memory. */
static struct batch_item *add_item(struct batch_list *l) {
  if (l->n == l->cap) {
    size_t cap = l->cap ? 2 * l->cap : 64;
    struct batch_item *it = realloc(l->item, cap * sizeof *it);
    if (it == NULL) return NULL;
    l->item = it;
    l->cap = cap;
  }
  struct batch_item *it = &l->item[l->n++];
  *it = (struct batch_item){0};
  return it;
}

/* 1 when name ends with suffix (case-insensitive). */
static int ends_ci(const char *name, const char *suffix) {
  size_t n = strlen(name), m = strlen(suffix);
  if (m > n) return 0;
  for (size_t i = 0; i < m; i++) {
    char a = name[n - m + i], b = suffix[i];
    if (a >= 'A' && a <= 'Z') a = (char)(a - 'A' + 'a');
    if (a != b) return 0;
  }
  return 1;
}

/* 1 when name has an extension of a recording (.csv .tsv .txt .hea). */
static int recording_name(const char *name) {
  return ends_ci(name, ".csv") || ends_ci(name, ".tsv") || ends_ci(name, ".txt") ||
         ends_ci(name, ".hea");
}

/* Length of the stem of a velocity recording's file name (STEM_u.EXT or
 * STEM_u2 .. STEM_u4, EXT csv, tsv or txt, case ignored), 0 when name is
 * not one. */
static size_t velocity_stem(const char *name) {
  if (!(ends_ci(name, ".csv") || ends_ci(name, ".tsv") || ends_ci(name, ".txt"))) return 0;
  size_t n = strlen(name) - 4; /* before the extension */
  if (n >= 1 && name[n - 1] >= '2' && name[n - 1] <= '0' + PF_FIT_MAX_VELOCITY) n--;
  if (n < 3 || (name[n - 1] != 'u' && name[n - 1] != 'U') || name[n - 2] != '_') return 0;
  return n - 2;
}

/* id of rel (a path relative to DIR): without extension, '/' as '_'. */
static void make_id(const char *rel, char *id, size_t size) {
  size_t n = strlen(rel) < size ? strlen(rel) : size - 1;
  memcpy(id, rel, n);
  id[n] = '\0';
  char *dot = strrchr(id, '.'), *slash = strrchr(id, '/');
  if (dot && dot != id && (slash == NULL || dot > slash + 1)) *dot = '\0';
  for (char *c = id; *c; c++)
    if (*c == '/') *c = '_';
}

/* Keeps path as a summary export. */
static enum pf_status add_summary(struct batch_list *l, const char *path, struct pf_error *err) {
  char **p = realloc(l->summary, (l->n_summaries + 1) * sizeof *p);
  if (p == NULL || (p[l->n_summaries] = strdup(path)) == NULL) {
    if (p) l->summary = p;
    return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  }
  l->summary = p;
  l->n_summaries++;
  return PF_OK;
}

/* Adds the file dir/rel (named name) as a single-recording input when its
 * name matches the pattern; a summary export is kept whatever its name. */
static enum pf_status add_file(struct batch_list *l, const struct batch_scan *sc,
                               const char *path, const char *rel, const char *name,
                               struct pf_error *err) {
  if (velocity_stem(name) > 0) { /* attached to its recording by attach_velocity */
    struct batch_item *it = add_item(l);
    if (it == NULL || (it->path[0] = strdup(path)) == NULL)
      return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
    it->n = 1;
    it->orphan_velocity = sc->pattern && fnmatch(sc->pattern, name, 0) != 0 ? 2 : 1;
    make_id(rel, it->id, sizeof it->id);
    return PF_OK;
  }
  enum pf_input_format f = PF_FMT_CSV;
  if (!ends_ci(path, ".hea") && pf_input_detect(path, &f, NULL) == PF_OK &&
      f == PF_FMT_SPHYGMOCOR_SUMMARY)
    return add_summary(l, path, err);
  if (sc->pattern && fnmatch(sc->pattern, name, 0) != 0) return PF_OK;
  struct batch_item *it = add_item(l);
  if (it == NULL || (it->path[0] = strdup(path)) == NULL)
    return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  it->n = 1;
  make_id(rel, it->id, sizeof it->id);
  return PF_OK;
}

/* The real folders a scan has entered (device and inode), so that each is
 * visited once whatever symbolic links lead to it (no loops). */
struct visited {
  size_t n, cap;
  struct { dev_t dev; ino_t ino; } *f;
};

/* 1 when (dev, ino) was visited; else records it and returns 0 (-1 when
 * out of memory). */
static int seen(struct visited *v, dev_t dev, ino_t ino) {
  for (size_t i = 0; i < v->n; i++)
    if (v->f[i].dev == dev && v->f[i].ino == ino) return 1;
  if (v->n == v->cap) {
    size_t cap = v->cap ? 2 * v->cap : 32;
    void *f = realloc(v->f, cap * sizeof *v->f);
    if (f == NULL) return -1;
    v->f = f;
    v->cap = cap;
  }
  v->f[v->n].dev = dev;
  v->f[v->n++].ino = ino;
  return 0;
}

static enum pf_status scan_dir(struct batch_list *l, const struct batch_scan *sc,
                               struct visited *v, const char *dir, const char *rel, int depth,
                               struct pf_error *err);

/* One directory entry of scan_dir. */
static enum pf_status scan_entry(struct batch_list *l, const struct batch_scan *sc,
                                 struct visited *v, const char *dir, const char *rel,
                                 const char *name, int depth, struct pf_error *err) {
  char path[4096], sub[4096];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  snprintf(sub, sizeof sub, "%s%s%s", rel, rel[0] ? "/" : "", name);
  struct stat st;
  if (stat(path, &st) != 0) return PF_OK;
  if (S_ISDIR(st.st_mode)) {
    if (!sc->recursive || depth > 64) return PF_OK;
    if (st.st_dev == sc->skip_dev && st.st_ino == sc->skip_ino) return PF_OK;
    int s = seen(v, st.st_dev, st.st_ino);
    if (s < 0) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
    if (s > 0) return PF_OK; /* a folder already scanned (a link to it, or a loop) */
    return scan_dir(l, sc, v, path, sub, depth + 1, err);
  }
  if (!S_ISREG(st.st_mode) || !recording_name(name)) return PF_OK;
  return add_file(l, sc, path, sub, name, err);
}

/* qsort comparison of strings. */
static int cmp_name(const void *a, const void *b) {
  return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Every recording in dir (and below when recursive), in name order. */
static enum pf_status scan_dir(struct batch_list *l, const struct batch_scan *sc,
                               struct visited *v, const char *dir, const char *rel, int depth,
                               struct pf_error *err) {
  DIR *d = opendir(dir);
  if (d == NULL) return pf_error_set(err, PF_ERR_IO, dir, 0, "cannot open directory: %s", strerror(errno));
  char **names = NULL;
  size_t n = 0, cap = 0;
  enum pf_status st = PF_OK;
  for (struct dirent *e; st == PF_OK && (e = readdir(d)) != NULL;) {
    if (e->d_name[0] == '.') continue;
    if (n == cap) {
      cap = cap ? 2 * cap : 64;
      char **nn = realloc(names, cap * sizeof *nn);
      if (nn == NULL) { st = PF_ERR_NOMEM; break; }
      names = nn;
    }
    if ((names[n] = strdup(e->d_name)) == NULL) st = PF_ERR_NOMEM;
    else n++;
  }
  closedir(d);
  if (n) qsort(names, n, sizeof *names, cmp_name);
  for (size_t i = 0; i < n && st == PF_OK; i++)
    st = scan_entry(l, sc, v, dir, rel, names[i], depth, err);
  for (size_t i = 0; i < n; i++) free(names[i]);
  free(names);
  if (st == PF_ERR_NOMEM && err && err->msg[0] == '\0') pf_error_set(err, st, dir, 0, "out of memory");
  return st;
}

/* 1 when path (DIR/NAME) without its extension is stem (stem_len chars). */
static int has_stem(const char *path, const char *stem, size_t stem_len) {
  const char *slash = strrchr(path, '/'), *dot = strrchr(path, '.');
  size_t n = dot && dot > (slash ? slash + 1 : path) ? (size_t)(dot - path) : strlen(path);
  return n == stem_len && strncmp(path, stem, n) == 0;
}

/* Moves each velocity item (orphan_velocity set by add_file) to the item
 * of its recording STEM.* in the same folder; those without one stay as
 * error items (orphan_velocity 1) or, when the pattern did not select
 * them, are dropped. */
static void attach_velocity(struct batch_list *l) {
  for (size_t i = 0; i < l->n; i++) {
    struct batch_item *v = &l->item[i];
    if (!v->orphan_velocity) continue;
    const char *slash = strrchr(v->path[0], '/');
    const char *name = slash ? slash + 1 : v->path[0];
    size_t stem_len = (size_t)(name - v->path[0]) + velocity_stem(name);
    for (size_t j = 0; j < l->n; j++) {
      struct batch_item *r = &l->item[j];
      if (r->orphan_velocity || r->n != 1 || r->n_velocity == PF_FIT_MAX_VELOCITY ||
          !has_stem(r->path[0], v->path[0], stem_len))
        continue;
      r->vinput[r->n_velocity] = 0;
      r->vpath[r->n_velocity++] = v->path[0];
      v->path[0] = NULL;
      v->n = 0; /* removed below */
      break;
    }
    if (v->n && v->orphan_velocity == 2) {
      free(v->path[0]);
      v->path[0] = NULL;
      v->n = 0;
    }
  }
  size_t k = 0;
  for (size_t i = 0; i < l->n; i++)
    if (l->item[i].n > 0) l->item[k++] = l->item[i];
  l->n = k;
}

/* The prefix of an id ending in "_aortic" / "_radial" (len), else 0. */
static size_t pair_prefix(const char *id, const char *tail) {
  size_t n = strlen(id), m = strlen(tail);
  return n > m && strcmp(id + n - m, tail) == 0 ? n - m : 0;
}

/* Joins ID_aortic and ID_radial items into one pair item ID. */
static void join_pairs(struct batch_list *l) {
  for (size_t i = 0; i < l->n; i++) {
    size_t p = pair_prefix(l->item[i].id, "_aortic");
    if (p == 0 || l->item[i].n != 1) continue;
    for (size_t j = 0; j < l->n; j++) {
      if (j == i || l->item[j].n != 1 || l->item[j].orphan_velocity ||
          l->item[i].orphan_velocity || pair_prefix(l->item[j].id, "_radial") != p ||
          strncmp(l->item[i].id, l->item[j].id, p) != 0)
        continue;
      struct batch_item *a = &l->item[i], *r = &l->item[j];
      a->path[1] = r->path[0];
      a->n = 2;
      a->pair = 1;
      a->id[p] = '\0';
      for (int k = 0; k < r->n_velocity; k++) { /* the radial recording's velocities */
        a->vinput[a->n_velocity] = 1;
        a->vpath[a->n_velocity++] = r->vpath[k];
      }
      r->n_velocity = 0;
      r->path[0] = NULL;
      r->n = 0; /* removed below */
      l->n_pairs++;
      break;
    }
  }
  size_t k = 0;
  for (size_t i = 0; i < l->n; i++)
    if (l->item[i].n > 0) l->item[k++] = l->item[i];
  l->n = k;
}

static int cmp_item(const void *a, const void *b) {
  return strcmp(((const struct batch_item *)a)->id, ((const struct batch_item *)b)->id);
}

/* 1 when id is the name of a file the batch (or `pulsefit index`) writes
 * in OUTDIR, so that OUTDIR/ID/ would take its place. */
static int output_name(const char *id) {
  static const char *const names[] = {"summary.csv", "summary.json", "index.csv", "index.json"};
  for (size_t i = 0; i < sizeof names / sizeof *names; i++)
    if (strcmp(id, names[i]) == 0) return 1;
  return 0;
}

/* Sorts by id; ids given twice, or clashing with an output, are an error
 * naming the files. */
static enum pf_status sort_unique(struct batch_list *l, const char *source, struct pf_error *err) {
  for (size_t i = 0; i < l->n; i++)
    if (output_name(l->item[i].id))
      return pf_error_set(err, PF_ERR_INVALID, source, 0,
                          "input id '%s' (%s) is the name of a batch output "
                          "(summary.csv, summary.json, index.csv, index.json); rename the file "
                          "or give it another id", l->item[i].id, l->item[i].path[0]);
  if (l->n) qsort(l->item, l->n, sizeof *l->item, cmp_item);
  for (size_t i = 1; i < l->n; i++)
    if (strcmp(l->item[i].id, l->item[i - 1].id) == 0)
      return pf_error_set(err, PF_ERR_INVALID, source, 0, "id '%s' given twice (%s and %s)",
                          l->item[i].id, l->item[i - 1].path[0], l->item[i].path[0]);
  return PF_OK;
}

enum pf_status pf_batch_list_scan(struct batch_list *l, const struct batch_scan *sc,
                               struct pf_error *err) {
  struct visited v = {0};
  struct stat top;
  enum pf_status st = PF_OK;
  if (stat(sc->dir, &top) == 0 && seen(&v, top.st_dev, top.st_ino) < 0)
    st = pf_error_set(err, PF_ERR_NOMEM, sc->dir, 0, "out of memory");
  if (st == PF_OK) st = scan_dir(l, sc, &v, sc->dir, "", 0, err);
  free(v.f);
  if (st == PF_OK) attach_velocity(l);
  if (st == PF_OK && sc->pairs) join_pairs(l);
  else if (st == PF_OK)
    for (size_t i = 0; i < l->n; i++)
      if (pair_prefix(l->item[i].id, "_aortic") || pair_prefix(l->item[i].id, "_radial"))
        l->n_unpaired++;
  if (st == PF_OK) st = sort_unique(l, sc->dir, err);
  return st;
}

/* State of a manifest read. */
struct manifest {
  struct batch_list *l;  /* the list being filled */
  const char *path;      /* the manifest */
  char base[4096];       /* its directory, for relative paths */
  char real_base[PATH_MAX]; /* that directory resolved (realpath) */
  int col[3];            /* columns of id, aorta, radial (-1 = absent) */
  int vcol[2][PF_FIT_MAX_VELOCITY]; /* columns of aorta.u, .u2 .. and radial.u, ... (-1) */
};

/* Finds the columns of the header row. */
static enum pf_status manifest_header(struct manifest *m, long line, size_t n,
                                      const char *const *f, struct pf_error *err) {
  const char *names[3][2] = {{"id", "id"}, {"aorta", "aortic"}, {"radial", "radial"}};
  for (int c = 0; c < 3; c++) {
    m->col[c] = -1;
    for (size_t i = 0; i < n; i++)
      if (strcmp(f[i], names[c][0]) == 0 || strcmp(f[i], names[c][1]) == 0) m->col[c] = (int)i;
  }
  if (m->col[0] < 0 || (m->col[1] < 0 && m->col[2] < 0))
    return pf_error_set(err, PF_ERR_PARSE, m->path, line,
                        "the header needs the columns id and aorta and/or radial");
  for (int c = 0; c < 2; c++)
    for (int k = 0; k < PF_FIT_MAX_VELOCITY; k++) {
      m->vcol[c][k] = -1;
      char a[32], b[32];
      snprintf(a, sizeof a, "%s.u%.0d", names[c + 1][0], k ? k + 1 : 0);
      snprintf(b, sizeof b, "%s.u%.0d", names[c + 1][1], k ? k + 1 : 0);
      for (size_t i = 0; i < n; i++)
        if (strcmp(f[i], a) == 0 || strcmp(f[i], b) == 0) m->vcol[c][k] = (int)i;
      if (m->vcol[c][k] >= 0 && m->col[c + 1] < 0)
        return pf_error_set(err, PF_ERR_PARSE, m->path, line,
                            "column %s names velocity recordings of %s, but there is no "
                            "column %s", f[m->vcol[c][k]], names[c + 1][0], names[c + 1][0]);
    }
  return PF_OK;
}

/* A manifest path: absolute, or relative to the manifest's directory. */
static char *manifest_path(const struct manifest *m, const char *p) {
  char buf[8192];
  if (p[0] == '/' || m->base[0] == '\0') snprintf(buf, sizeof buf, "%s", p);
  else snprintf(buf, sizeof buf, "%s/%s", m->base, p);
  return strdup(buf);
}

/* 1 when path is real_base or below it. */
static int below(const char *real_base, const char *path) {
  size_t n = strlen(real_base);
  if (n == 1) return path[0] == '/'; /* the manifest is in / */
  return strncmp(path, real_base, n) == 0 && (path[n] == '/' || path[n] == '\0');
}

/* 1 when manifest path p (full: as manifest_path made it) stays inside the
 * manifest's directory: no ".." component, and below its real path once
 * resolved (symbolic links followed); a missing file is judged by its
 * name (an absolute one must name the directory) and fails later. */
static int inside_manifest_dir(const struct manifest *m, const char *p, const char *full) {
  for (const char *c = p; (c = strstr(c, "..")) != NULL; c += 2)
    if ((c == p || c[-1] == '/') && (c[2] == '\0' || c[2] == '/')) return 0;
  char real[PATH_MAX];
  if (realpath(full, real) != NULL) return below(m->real_base, real);
  return p[0] != '/' || below(m->real_base, p);
}

/* The manifest cell p (line `line`) as a path in *out (malloc'd, kept
 * there even on error for the caller's cleanup), refused when it leaves
 * the manifest's directory. */
static enum pf_status resolve_path(const struct manifest *m, const char *p, long line, char **out,
                                   struct pf_error *err) {
  if ((*out = manifest_path(m, p)) == NULL)
    return pf_error_set(err, PF_ERR_NOMEM, m->path, line, "out of memory");
  if (!inside_manifest_dir(m, p, *out))
    return pf_error_set(err, PF_ERR_INVALID, m->path, line,
                        "path '%.200s' is outside the manifest's directory %.200s "
                        "(paths must stay below it)", p, m->real_base);
  return PF_OK;
}

static enum pf_status manifest_row(void *user, long line, size_t n, const char *const *f,
                                   struct pf_error *err) {
  struct manifest *m = user;
  if (m->col[0] == -2) return manifest_header(m, line, n, f, err);
  const char *id = (size_t)m->col[0] < n ? f[m->col[0]] : "";
  if (id[0] == '\0' || strchr(id, '/') || strcmp(id, ".") == 0 || strcmp(id, "..") == 0 ||
      strlen(id) >= sizeof m->l->item[0].id)
    return pf_error_set(err, PF_ERR_INVALID, m->path, line, "bad id '%s' (empty, too long or with '/')", id);
  struct batch_item *it = add_item(m->l);
  if (it == NULL) return pf_error_set(err, PF_ERR_NOMEM, m->path, line, "out of memory");
  snprintf(it->id, sizeof it->id, "%s", id);
  for (int c = 1; c <= 2; c++) {
    const char *p = m->col[c] >= 0 && (size_t)m->col[c] < n ? f[m->col[c]] : "";
    if (p[0] == '\0') continue;
    it->site_hint[it->n] = c == 1 ? "aorta" : "radial";
    enum pf_status st = resolve_path(m, p, line, &it->path[it->n++], err);
    if (st != PF_OK) return st;
  }
  if (it->n == 0) return pf_error_set(err, PF_ERR_INVALID, m->path, line, "id '%s' has no file", id);
  for (int c = 0; c < 2; c++) /* velocity recordings of the aorta, then of the radial file */
    for (int k = 0; k < PF_FIT_MAX_VELOCITY; k++) {
      int col = m->vcol[c][k];
      const char *p = col >= 0 && (size_t)col < n ? f[col] : "";
      if (p[0] == '\0') continue;
      const char *site = c == 0 ? "aorta" : "radial";
      int input = -1;
      for (int j = 0; j < it->n && input < 0; j++)
        if (strcmp(it->site_hint[j], site) == 0) input = j;
      if (input < 0)
        return pf_error_set(err, PF_ERR_INVALID, m->path, line,
                            "id '%s': a velocity recording of %s (%.200s) but no %s file", id,
                            site, p, site);
      it->vinput[it->n_velocity] = input;
      enum pf_status st = resolve_path(m, p, line, &it->vpath[it->n_velocity++], err);
      if (st != PF_OK) return st;
    }
  it->pair = it->n == 2;
  m->l->n_pairs += it->pair;
  return PF_OK;
}

enum pf_status pf_batch_list_manifest(struct batch_list *l, const char *path,
                                   struct pf_error *err) {
  /* "-": the manifest on standard input, its paths relative to (and below)
   * the current directory; read once through a private copy (spool.h),
   * messages name it "stdin". */
  int from_stdin = strcmp(path, "-") == 0;
  const char *name = from_stdin ? "stdin" : path;
  struct manifest m = {.l = l, .path = name, .col = {-2, -1, -1}};
  snprintf(m.base, sizeof m.base, "%s", from_stdin ? "" : path);
  char *slash = strrchr(m.base, '/');
  if (slash) *slash = '\0';
  else m.base[0] = '\0';
  if (slash == m.base) snprintf(m.base, sizeof m.base, "/");
  if (realpath(m.base[0] ? m.base : ".", m.real_base) == NULL)
    return pf_error_set(err, PF_ERR_IO, name, 0, "cannot open: %s", strerror(errno));
  char tmp[4096] = "";
  enum pf_status st = from_stdin ? pf_spool_stream("/dev/stdin", tmp, sizeof tmp, err) : PF_OK;
  if (st == PF_OK) st = pf_csv_read(from_stdin ? tmp : path, ',', 1, manifest_row, &m, err);
  if (tmp[0]) unlink(tmp);
  if (st != PF_OK && from_stdin && err != NULL &&
      (strcmp(err->file, tmp) == 0 || strcmp(err->file, "/dev/stdin") == 0))
    snprintf(err->file, sizeof err->file, "stdin");
  if (st == PF_OK && m.col[0] == -2) st = pf_error_set(err, PF_ERR_PARSE, name, 1, "empty manifest");
  if (st == PF_OK) st = sort_unique(l, name, err);
  return st;
}

unsigned long pf_batch_shard_of(const char *key, unsigned long n) {
  char hex[PF_SHA256_HEX];
  pf_sha256_buffer(key, strlen(key), hex);
  unsigned long long h = 0;
  for (int i = 0; i < 16; i++) {
    char c = hex[i];
    h = h << 4 | (unsigned long long)(c <= '9' ? c - '0' : c - 'a' + 10);
  }
  return n ? (unsigned long)(h % n) : 0;
}

/* The shard key of an item: its first path relative to dir, or its id. */
static const char *shard_key(const struct batch_item *it, const char *dir) {
  size_t d = dir ? strlen(dir) : 0;
  if (d == 0 || strncmp(it->path[0], dir, d) != 0 || it->path[0][d] != '/') return it->id;
  const char *rel = it->path[0] + d;
  while (*rel == '/') rel++;
  return rel;
}

void pf_batch_list_shard(struct batch_list *l, const char *dir, unsigned long k, unsigned long n) {
  size_t kept = 0;
  for (size_t i = 0; i < l->n; i++) {
    struct batch_item *it = &l->item[i];
    if (pf_batch_shard_of(shard_key(it, dir), n) == k) {
      l->item[kept++] = *it;
      continue;
    }
    l->n_pairs -= it->pair != 0;
    for (int j = 0; j < 2; j++) free(it->path[j]);
    for (int j = 0; j < it->n_velocity; j++) free(it->vpath[j]);
    free(it->match);
  }
  l->n = kept;
}
