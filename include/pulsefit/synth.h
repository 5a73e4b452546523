/* synth.h: synthetic beats from the forward model with seeded Gaussian
 * noise, for recovery studies (pulsefit synth / pulsefit recover). */
/* Contract: pf_synth_beat allocates *out (the caller frees it with
 * pf_beat_free); the noise comes from its own seeded generator (no global
 * state), so the same seed gives the same beat in any thread. Stack:
 * small. */
#ifndef PULSEFIT_SYNTH_H
#define PULSEFIT_SYNTH_H

#include "pulsefit/params.h"
#include "pulsefit/waveform.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The pressure of site `site` of p (Eq. 21) sampled at rate_hz from t = 0
 * for duration_s, plus N(0, noise_mmhg^2) noise. The caller frees *out. */
PF_API enum pf_status pf_synth_beat(const struct pf_params *p, int site, double rate_hz,
                                    double duration_s, double noise_mmhg,
                                    unsigned long long seed, struct pf_beat **out,
                                    struct pf_error *err);

#ifdef __cplusplus
}
#endif

#endif
