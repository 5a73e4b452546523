/* fit_settings.h: the one list of the settings that change a fit. Each
 * X(ID, option, arg, help, key) is a command-line option of `pulsefit fit`
 * and `pulsefit batch` (src/cli/fit_opts.h expands the list into their
 * option tables, so into --help and the man page, and into the ids its
 * handler switches on), a term of the settings text whose hash --resume
 * compares, and a key of summary.json's "settings" (src/batch/settings.c
 * switches on the ids with no default, so -Wswitch names a setting left
 * out). PF_FIT_FIXED_SETTINGS are the fit options no option of their own
 * sets: hashed and written too, for programs that change them (and
 * profile_params, the names --profile NAME collects).
 *
 * The help texts are expanded only in the CLI (fit_opts.h), where
 * CLI_INPUT_FORMATS (cli.h) is defined.
 *
 * To add a fit option: a line here, a case in cli_fit_opt (fit_opts.c) and
 * one in setting_value (settings.c). */
#ifndef PULSEFIT_BATCH_FIT_SETTINGS_H
#define PULSEFIT_BATCH_FIT_SETTINGS_H

#define PF_FIT_SETTINGS(X)                                                                        \
  X(SEED, "seed", "N", "seed of the start points and of NLopt (default 1)", "seed")               \
  X(TRIES, "tries", "N", "keep the best of N fits with seeds S..S+N-1, S = --seed (default 1)",   \
    "tries")                                                                                      \
  X(CONFIRM_RUNS, "confirm-runs", "N",                                                            \
    "without --tries: up to N more runs while the optimum is unconfirmed (default 3; 0 = none)",  \
    "confirm_runs")                                                                               \
  X(ALGORITHM, "algorithm", "NAME", "NLopt algorithm of the global stage (default bobyqa)",       \
    "algorithm")                                                                                  \
  X(STARTS, "starts", "N", "starts per stage (default 8 + 8 per new term, 4 + 4 later)", "starts") \
  X(MAXEVAL, "maxeval", "N", "cap on the search and polish evaluations (default 200000)",        \
    "maxeval")                                                                                    \
  X(MAX_OMEGA, "max-omega", "RAD_S", "cap on eps_b/(2 t_b) (default Nyquist/8)",                  \
    "max_omega_rad_s")                                                                            \
  X(PROFILE, "profile", "MODE|NAME",                                                             \
    "u_c's 95% set: global (profile across its bounds), local (inside the fitted basin) or off; " \
    "or a free parameter SECTION.KEY (e.g. F.c) to profile globally too (repeatable)",            \
    "profile_u_c")                                                                                \
  X(NO_PROFILE, "no-profile", NULL, "the same as --profile off", NULL)                            \
  X(NO_STAGES, "no-stages", NULL, "fit all terms at once instead of term by term", "staged")      \
  X(TERMS, "terms", "auto|all",                                                                   \
    "auto: fit 1 to K terms per site (K: the terms the parameter file declares) and keep the "   \
    "lowest BIC; all: the K terms (default)", "terms")                                           \
  X(NOISE, "noise-mmHg", "SD",                                                                    \
    "the pressure noise sigma_P, mmHg: sigma of chi^2 and its AIC/BIC, and with a velocity "     \
    "recording the pressure rows' sigma in the objective (default: none; chi^2 is the sum of "   \
    "squares and sigma is estimated from the residual; a velocity fit uses 0.5)", "noise_mmHg")   \
  X(NOISE_LC, "noise-mmhg", "SD", "the same as --noise-mmHg", NULL)                               \
  X(RESAMPLE, "resample", "HZ",                                                                   \
    "resample beats to HZ (default 128 Hz when faster than 192 Hz; 0 = never)", "resample_hz")    \
  X(INPUT_FORMAT, "input-format", "FMT", "input format: " CLI_INPUT_FORMATS " (default auto)",     \
    "format")                                                                                     \
  X(FORMAT, "format", "FMT", "old name of --input-format (goes in the next version)", NULL)       \
  X(SIGNAL, "signal", "NAME", "signal to use (WFDB name or 0-based number, or SphygmoCor "        \
    "radial-avg|aortic-avg)", "signal")                                                           \
  X(FROM, "from", "TIME", "start of the window from the record start: seconds or hh:mm:ss",      \
    "from_s")                                                                                     \
  X(TO, "to", "TIME", "end of the window: seconds or hh:mm:ss", "to_s")                          \
  X(RATE, "rate", "HZ", "sampling rate of a one-column CSV", "rate_hz")                           \
  X(PLOT_FORMAT, "plot-format", "png|svg", "format of the plots (default png)", "plot_format") \
  X(VELOCITY_NOISE, "velocity-noise-m-s", "M_S",                                                 \
    "sigma_u of every velocity recording (default 0.03 m/s)", "velocity_noise_m_s")

/* Y(ID, key): fit options with no command-line option. */
#define PF_FIT_FIXED_SETTINGS(Y)                                                                  \
  Y(LOCAL_MAXEVAL, "local_maxeval")                                                               \
  Y(POLISH_COUNT, "polish_count")                                                                 \
  Y(POLISH_MAXITER, "polish_maxiter")                                                             \
  Y(FTOL_REL, "ftol_rel")                                                                         \
  Y(XTOL_REL, "xtol_rel")                                                                         \
  Y(DENSE_FACTOR, "dense_factor")                                                                 \
  Y(PROFILE_PARAMS, "profile_params")

#endif
