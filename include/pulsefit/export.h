/* export.h: PF_API marks the declarations of the public API. libpulsefit is
 * compiled with -fvisibility=hidden, so only PF_API functions are exported
 * from libpulsefit.so; everything else (the internal helpers shared between
 * the library's files, all named pf_ too) stays inside it. In the static
 * library every global symbol starts with pf_ (docs/architecture.md,
 * scripts/check-exports.sh). */
#ifndef PULSEFIT_EXPORT_H
#define PULSEFIT_EXPORT_H

#if defined(__GNUC__) || defined(__clang__)
#define PF_API __attribute__((visibility("default")))
#else
#define PF_API
#endif

#endif
