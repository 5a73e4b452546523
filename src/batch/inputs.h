/* batch_inputs.h: selecting the inputs of `pulsefit batch` (a directory
 * scan or a manifest) into a list of uniquely named items, sorted by id. */
#ifndef PULSEFIT_BATCH_INPUTS_H
#define PULSEFIT_BATCH_INPUTS_H

#include <stddef.h>
#include <sys/types.h>

#include "pulsefit/fit.h"
#include "pulsefit/status.h"

struct batch_match;

/* Velocity recordings of one input: up to PF_FIT_MAX_VELOCITY for each of
 * its (at most 2) pressure recordings. */
#define BATCH_MAX_VELOCITY (2 * PF_FIT_MAX_VELOCITY) /* batch_summary.h */

/* One input of a batch: a recording, or an aortic-radial pair. */
struct batch_item {
  char id[256];              /* unique id: OUTDIR/ID/ holds its outputs */
  int n;                     /* recordings: 1, or 2 for a pair */
  char *path[2];             /* the files (malloc'd); a pair is aortic, radial */
  const char *site_hint[2];  /* "aorta" / "radial" from a manifest, or NULL */
  int pair;                  /* 1: fit jointly with the pair parameter file */
  struct batch_match *match; /* its summary-export match (malloc'd), or NULL */
  int n_velocity;            /* velocity recordings (docs/formats.md, "Velocity recordings in
                                a batch"), 0 .. BATCH_MAX_VELOCITY */
  char *vpath[BATCH_MAX_VELOCITY]; /* their files (malloc'd) */
  int vinput[BATCH_MAX_VELOCITY];  /* the recording path[k] whose site each one is of */
  int orphan_velocity;       /* 1: path[0] is named as a velocity recording (STEM_u.csv) with
                                no recording STEM.* beside it: the item is an error row */
};

/* The inputs. */
struct batch_list {
  size_t n, cap;             /* items, allocated */
  struct batch_item *item;   /* sorted by id */
  size_t n_pairs;            /* pair items */
  size_t n_unpaired;         /* *_aortic / *_radial files left single (no pair file) */
  size_t n_summaries;        /* SphygmoCor summary exports found (read, not fitted) */
  char **summary;            /* their paths (malloc'd), in scan order */
};

/* How to scan a directory. */
struct batch_scan {
  const char *dir;           /* DIR */
  const char *pattern;       /* --pattern GLOB on file names, NULL = all */
  int recursive;             /* --recursive */
  int pairs;                 /* 1: join ID_aortic.* and ID_radial.* */
  dev_t skip_dev;            /* a directory not to descend into (OUTDIR) */
  ino_t skip_ino;            /*   its inode */
};

void pf_batch_list_free(struct batch_list *l);

/* Adds the recordings (.csv .tsv .txt .hea) under sc->dir whose name
 * matches sc->pattern; SphygmoCor summary exports (whatever the pattern)
 * go to l->summary instead. The id is the path below DIR without
 * its extension, '/' written '_'. PF_ERR_INVALID when two files give one id.
 * A file STEM_u.EXT (or STEM_u2 .. STEM_u4; EXT csv, tsv or txt; case
 * ignored) is a velocity recording of the recording STEM.* in its folder
 * (whatever the pattern); one without such a recording is kept as an
 * item with orphan_velocity set when it matches the pattern. */
enum pf_status pf_batch_list_scan(struct batch_list *l, const struct batch_scan *sc,
                               struct pf_error *err);

/* Adds the rows of a manifest CSV with a header naming id and aorta
 * and/or radial (paths relative to the manifest's directory); the columns
 * aorta.u (aortic.u), radial.u and SITE.u2 .. SITE.u4 name velocity
 * recordings of that site's recording. */
enum pf_status pf_batch_list_manifest(struct batch_list *l, const char *path,
                                   struct pf_error *err);

/* The shard (0 .. n-1) of an input key: the first 64 bits of the SHA-256
 * of key, modulo n. Stable across machines, runs and directory names. */
unsigned long pf_batch_shard_of(const char *key, unsigned long n);

/* Keeps only the items of shard k (0-based) of n (summary paths stay): for a directory scan the
 * key is the first file's path relative to dir, for a manifest (dir NULL
 * or "") the id. The dropped items are freed; the order is kept. */
void pf_batch_list_shard(struct batch_list *l, const char *dir, unsigned long k, unsigned long n);

#endif
