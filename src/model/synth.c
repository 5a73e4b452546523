/* synth.c: synthetic beats (synth.h). */
#include <math.h>

#include "pulsefit/model.h"
#include "pulsefit/synth.h"
#include "base/util.h"

enum pf_status pf_synth_beat(const struct pf_params *p, int site, double rate_hz,
                             double duration_s, double noise_mmhg,
                             unsigned long long seed, struct pf_beat **out,
                             struct pf_error *err) {
  *out = NULL;
  if (!(rate_hz > 0) || !(duration_s > 0) || !(noise_mmhg >= 0) ||
      duration_s * rate_hz > 1e7 || duration_s * rate_hz < 8)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                        "need rate > 0, noise >= 0 and 8 .. 1e7 samples");
  struct pf_model m;
  enum pf_status st = pf_model_init(&m, p, site, err);
  if (st != PF_OK) return st;
  struct pf_beat *b = pf_beat_alloc((size_t)floor(duration_s * rate_hz + 0.5), rate_hz);
  if (b == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  struct pf_model_out o = {.P_mmHg = b->p_mmhg};
  if ((st = pf_model_eval(&m, b->t_s, b->n, &o)) != PF_OK) {
    pf_beat_free(b);
    return pf_error_set(err, st, p->file, 0, "the model is not finite at these parameters");
  }
  struct pf_rng r;
  pf_rng_seed(&r, seed, PF_RNG_STREAM_SYNTH);
  for (size_t j = 0; j < b->n; j++) b->p_mmhg[j] += noise_mmhg * pf_rng_normal(&r);
  *out = b;
  return PF_OK;
}
