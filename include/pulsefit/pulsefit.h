/* pulsefit.h: the whole public API in one include (each header also
 * stands alone). docs/architecture.md lists what each one holds; pulsefit(3)
 * is the manual. */
#ifndef PULSEFIT_PULSEFIT_H
#define PULSEFIT_PULSEFIT_H

#include "pulsefit/version.h"
#include "pulsefit/status.h"
#include "pulsefit/units.h"
#include "pulsefit/waveform.h"
#include "pulsefit/indices.h"
#include "pulsefit/params.h"
#include "pulsefit/model.h"
#include "pulsefit/synth.h"
#include "pulsefit/fit.h"
#include "pulsefit/recover.h"
#include "pulsefit/clinical.h"
#include "pulsefit/batch.h"

#endif
