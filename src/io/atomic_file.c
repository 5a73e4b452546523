/* atomic_file.c: output files written to a temporary file in the target
 * directory and renamed into place, so readers see all or nothing. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "io/output.h"

/* The temporary name of PATH is PATH.tmpXXXXXX (mkstemp's six characters). */
#define TMP_MARK ".tmp"
#define TMP_TAIL "XXXXXX"
#define TMP_LEN (sizeof TMP_MARK - 1 + sizeof TMP_TAIL - 1)

int pf_out_is_temp_name(const char *name) {
  size_t n = strlen(name);
  return n > TMP_LEN && memcmp(name + n - TMP_LEN, TMP_MARK, sizeof TMP_MARK - 1) == 0;
}

void pf_out_remove_stale(const char *dir) {
  DIR *d = opendir(dir);
  if (d == NULL) return;
  for (struct dirent *e; (e = readdir(d)) != NULL;) {
    if (!pf_out_is_temp_name(e->d_name)) continue;
    char p[8192];
    snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
    unlink(p);
  }
  closedir(d);
}

enum pf_status pf_out_open(struct pf_out *o, const char *path,
                           struct pf_error *err) {
  memset(o, 0, sizeof *o);
  if (strcmp(path, "-") == 0) { /* standard output, left open */
    snprintf(o->path, sizeof o->path, "(stdout)");
    o->direct = 2;
    o->f = stdout;
    return PF_OK;
  }
  if (strlen(path) + TMP_LEN + 1 > sizeof o->tmp)
    return pf_error_set(err, PF_ERR_IO, path, 0, "output path is too long");
  snprintf(o->path, sizeof o->path, "%s", path);
  struct stat st;
  if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
    return pf_error_set(err, PF_ERR_IO, path, 0, "output path is a directory");
  if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
    /* Never rename over a device or a pipe: write to it directly. */
    o->direct = 1;
    o->f = fopen(path, "w");
    if (o->f == NULL)
      return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open output: %s", strerror(errno));
    return PF_OK;
  }
  snprintf(o->tmp, sizeof o->tmp, "%s" TMP_MARK TMP_TAIL, path);
  int fd = mkstemp(o->tmp);
  if (fd < 0) {
    o->tmp[0] = '\0';
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot create output: %s",
                        strerror(errno));
  }
  fchmod(fd, 0644);
  o->f = fdopen(fd, "w");
  if (o->f == NULL) {
    close(fd);
    unlink(o->tmp);
    o->tmp[0] = '\0';
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open output");
  }
  return PF_OK;
}

enum pf_status pf_out_finish(struct pf_out *o, struct pf_error *err) {
  if (o->f == NULL) return pf_error_set(err, PF_ERR_IO, o->path, 0, "not open");
  if (o->direct) {
    errno = 0;
    int bad = fflush(o->f) != 0 || ferror(o->f);
    int e = errno;
    if (o->direct != 2) bad |= fclose(o->f) != 0; /* stdout stays open */
    if (e == 0) e = errno;
    o->f = NULL;
    if (!bad) return PF_OK;
    return e ? pf_error_set(err, PF_ERR_IO, o->path, 0, "cannot write output: %s", strerror(e))
             : pf_error_set(err, PF_ERR_IO, o->path, 0, "cannot write output");
  }
  int bad = fflush(o->f) != 0 || ferror(o->f) || fsync(fileno(o->f)) != 0;
  int e = errno;
  bad |= fclose(o->f) != 0;
  o->f = NULL;
  if (!bad) return PF_OK;
  unlink(o->tmp);
  o->tmp[0] = '\0';
  return pf_error_set(err, PF_ERR_IO, o->path, 0, "cannot write output: %s", strerror(e));
}

enum pf_status pf_out_publish(struct pf_out *o, struct pf_error *err) {
  if (o->tmp[0] == '\0') return PF_OK; /* written in place */
  if (rename(o->tmp, o->path) == 0) {
    o->tmp[0] = '\0';
    return PF_OK;
  }
  int e = errno;
  unlink(o->tmp);
  o->tmp[0] = '\0';
  return pf_error_set(err, PF_ERR_IO, o->path, 0, "cannot write output: %s", strerror(e));
}

enum pf_status pf_out_commit(struct pf_out *o, struct pf_error *err) {
  enum pf_status st = pf_out_finish(o, err);
  return st == PF_OK ? pf_out_publish(o, err) : st;
}

void pf_out_abort(struct pf_out *o) {
  if (o->f != NULL && o->direct != 2) fclose(o->f);
  o->f = NULL;
  if (o->tmp[0] != '\0') unlink(o->tmp);
  o->tmp[0] = '\0';
}

int pf_same_file(const char *a, const char *b) {
  struct stat sa, sb;
  if (stat(a, &sa) != 0 || stat(b, &sb) != 0) return 0;
  return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}
