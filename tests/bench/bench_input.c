/* bench_input.c: times the input layer on the full 600 s ABP of PhysioNet
 * record 03700181 (75000 samples at 125 Hz): read + validate
 * (pf_recording_read) and beat detection + ensemble average
 * (pf_beat_from_recording), best of N runs. Usage:
 *   bench_input [RECORD] [RUNS]   (default ../shared/.../03700181, 20) */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "pulsefit/waveform.h"

/* Monotonic wall time, s. */
static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
  const char *rec = argc > 1 ? argv[1]
                             : "../shared/datasets/raw/physionet-mimicdb/03700181";
  int runs = argc > 2 ? atoi(argv[2]) : 20;
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.signal = "ABP";
  double best_read = 1e30, best_beat = 1e30, best_all = 1e30;
  struct pf_input_report rep;
  for (int k = 0; k < runs; k++) {
    struct pf_recording *r = NULL;
    struct pf_beat *b = NULL;
    struct pf_error err = {0};
    double t0 = now_s();
    if (pf_recording_read(rec, &o, &r, &rep, &err) != PF_OK) {
      fprintf(stderr, "bench_input: %s: %s\n", err.file, err.msg);
      return 1;
    }
    double t1 = now_s();
    if (pf_beat_from_recording(r, &b, &rep, &err) != PF_OK) {
      fprintf(stderr, "bench_input: %s\n", err.msg);
      return 1;
    }
    double t2 = now_s();
    best_read = t1 - t0 < best_read ? t1 - t0 : best_read;
    best_beat = t2 - t1 < best_beat ? t2 - t1 : best_beat;
    best_all = t2 - t0 < best_all ? t2 - t0 : best_all;
    pf_beat_free(b);
    pf_recording_free(r);
  }
  printf("record %s: %zu samples at %g Hz (%.0f s), %d beats found, %d used\n", rec,
         rep.n_samples, rep.rate_hz, rep.duration_s, rep.beats_found, rep.beats_used);
  printf("best of %d: read+validate %.4f s, beats+average %.4f s, total %.4f s "
         "(goal < 0.2 s)\n", runs, best_read, best_beat, best_all);
  return 0;
}
