/* output.h: writing results safely and readably. Atomic output files (a
 * temporary file renamed into place, so an interrupted run never leaves a
 * half-written output), the CSV writer (over libcsv, csv_io.c) and the
 * JSON document builder (over cJSON, json_cjson.c). */
#ifndef PULSEFIT_OUTPUT_H
#define PULSEFIT_OUTPUT_H

#include <stdio.h>

#include "pulsefit/status.h"

/* An output file being written: FILE *f points at a temporary file next to
 * the final path until pf_out_commit renames it into place. */
struct pf_out {
  FILE *f;          /* write here */
  char path[4096];  /* final path */
  char tmp[4096];   /* temporary path in the same directory */
  int direct;       /* 1: path is a device or pipe, written in place;
                       2: path is "-", standard output (never closed) */
};

/* Opens a temporary file for path. "-" is standard output. A path that
 * exists and is not a regular file (/dev/null, /dev/stdout, a pipe) is
 * written in place instead; a directory is refused. Returns PF_ERR_IO (err
 * says why). */
enum pf_status pf_out_open(struct pf_out *o, const char *path,
                           struct pf_error *err);

/* pf_out_finish, then pf_out_publish. */
enum pf_status pf_out_commit(struct pf_out *o, struct pf_error *err);

/* Flushes, syncs and closes the temporary file, which stays unpublished
 * (for a set of files published together or not at all). On failure the
 * temporary file is removed and PF_ERR_IO returned. */
enum pf_status pf_out_finish(struct pf_out *o, struct pf_error *err);

/* Renames a finished temporary file into place (nothing to do for one
 * written in place). On failure it is removed and PF_ERR_IO returned. */
enum pf_status pf_out_publish(struct pf_out *o, struct pf_error *err);

/* Closes and removes the temporary file (finished or not); harmless on a
 * closed or published pf_out. */
void pf_out_abort(struct pf_out *o);

/* 1 when name (a file name or a path) has the form of pf_out_open's
 * temporary files, PATH.tmpXXXXXX: a left-over of a killed run. */
int pf_out_is_temp_name(const char *name);

/* Removes the left-over temporary files (pf_out_is_temp_name) of dir;
 * harmless when dir cannot be read. Not safe while another process writes
 * outputs in dir. */
void pf_out_remove_stale(const char *dir);

/* 1 when a and b name the same existing file (same device and inode). */
int pf_same_file(const char *a, const char *b);

/* CSV: one field at a time. `first` is 1 for the first field of a row.
 * Text is quoted by libcsv when it needs to be; numbers use %.10g and NaN
 * or Inf are written as an empty field. */
void pf_csv_put_text(FILE *f, const char *text, int first);
void pf_csv_put_number(FILE *f, double v, int first);
void pf_csv_end_row(FILE *f);

/* A JSON value under construction (an opaque cJSON wrapper). */
struct pf_json;

/* New empty object / array; NULL when out of memory. */
struct pf_json *pf_json_object(void);
struct pf_json *pf_json_array(void);

/* Adds to an object (key) or an array (key NULL). A non-finite number is
 * written as null; pf_json_add_number_or_reason then adds KEY_reason too.
 * Adding a child transfers its ownership to the parent. Returns PF_OK or
 * PF_ERR_NOMEM. */
enum pf_status pf_json_add_number(struct pf_json *j, const char *key, double v);
enum pf_status pf_json_add_number_or_reason(struct pf_json *j, const char *key,
                                            double v, const char *reason);
enum pf_status pf_json_add_string(struct pf_json *j, const char *key,
                                  const char *s);
enum pf_status pf_json_add_bool(struct pf_json *j, const char *key, int b);
enum pf_status pf_json_add_null(struct pf_json *j, const char *key);
enum pf_status pf_json_add(struct pf_json *j, const char *key,
                           struct pf_json *child);

/* Writes j, pretty-printed, with a final newline. Returns PF_ERR_IO or
 * PF_ERR_NOMEM on failure. */
enum pf_status pf_json_write(const struct pf_json *j, FILE *f);

/* Frees j and its children; NULL is harmless. */
void pf_json_free(struct pf_json *j);

#endif
