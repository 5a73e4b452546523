# pulsefit: one GNU Makefile. Build output goes in $(BUILD) (build/ by default).
#
#   make            library + CLI           make test      every test
#   make demo       deps, build, example    make sanitize  tests under ASan+UBSan
#   make valgrind   tests under memcheck    make bench     forward-model benchmark
#   make deps       apt-get what is missing make lint      cppcheck + clang-tidy

BUILD   ?= build
CC      ?= gcc
PKGS    := gsl nlopt inih libcjson plplot nettle libpng
DEB_PKGS := libgsl-dev libnlopt-dev libcsv-dev libcmocka-dev libinih-dev \
            libcjson-dev libplplot-dev plplot-driver-cairo libpng-dev pkg-config \
            python3-scipy python3-numpy nettle-dev valgrind clang libclang-rt-14-dev \
            g++ binutils universal-ctags

OPT     ?= -O2 -g
WARN    := -Wall -Wextra -Werror -Wpedantic -Wshadow -Wstrict-prototypes \
           -Wmissing-prototypes
CFLAGS  += -std=c11 $(OPT) $(WARN) -MMD -MP -D_XOPEN_SOURCE=700 \
           -Iinclude -Isrc $(shell pkg-config --cflags $(PKGS) 2>/dev/null) \
           $(EXTRA_CFLAGS)
LDLIBS  += $(shell pkg-config --libs $(PKGS) 2>/dev/null) -lcsv -lm -lpthread
LDFLAGS += $(EXTRA_LDFLAGS)

# The library: one folder per layer (docs/architecture.md); the CLI on top.
LAYERS   := base io input model fit report batch
LIB_SRC  := $(sort $(foreach l,$(LAYERS),$(wildcard src/$(l)/*.c)))
CLI_SRC  := $(sort $(wildcard src/cli/*.c))
TEST_SRC := $(sort $(wildcard tests/test_*.c))
BENCH_SRC := $(sort $(wildcard tests/bench/bench_*.c))

LIB_OBJ  := $(LIB_SRC:%.c=$(BUILD)/%.o)
CLI_OBJ  := $(CLI_SRC:%.c=$(BUILD)/%.o)
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
BENCH_BIN := $(BENCH_SRC:tests/bench/%.c=$(BUILD)/bench/%)
.DEFAULT_GOAL := all
LIB      := $(BUILD)/libpulsefit.a
BIN      := $(BUILD)/pulsefit

# The version (include/pulsefit/version.h) and the shared library's soname:
# libpulsefit.so.MAJOR, or libpulsefit.so.0.MINOR while MAJOR is 0 (then the
# ABI may change with MINOR).
vpart    = $(shell sed -n 's/^\#define PF_VERSION_$(1) \([0-9]*\)$$/\1/p' include/pulsefit/version.h)
VERSION  := $(call vpart,MAJOR).$(call vpart,MINOR).$(call vpart,PATCH)
SOVER    := $(if $(filter 0,$(call vpart,MAJOR)),0.$(call vpart,MINOR),$(call vpart,MAJOR))
SONAME   := libpulsefit.so.$(SOVER)
SO       := $(BUILD)/libpulsefit.so.$(VERSION)

# The library's objects are position independent (they also make the .so)
# and hide every symbol that its public headers do not mark PF_API
# (include/pulsefit/export.h, scripts/check-exports.sh).
# Objects built before the library was position independent and hidden
# are rebuilt once: they depend on this stamp. (Not on a hash of all flags:
# `make BUILD=build/sanitize install`, which test_install runs, must not
# rebuild a tree made with other OPT/EXTRA_CFLAGS.)
$(LIB_OBJ): CFLAGS += -fPIC -fvisibility=hidden
LIB_STAMP := $(BUILD)/lib-objects-fpic-hidden
$(LIB_OBJ): $(LIB_STAMP)
$(LIB_STAMP):
	@mkdir -p $(@D)
	@rm -f $(BUILD)/lib-flags-*
	@touch $@

.PHONY: all test sanitize valgrind demo deps bench bench-input bench-fit bench-peer bench-recover bench-recover-velocity clean format lint install uninstall \
        fuzz fuzz-smoke fuzz-cov FORCE
all: $(BIN) $(SO)

$(LIB): $(LIB_OBJ)
	@mkdir -p $(@D)
	rm -f $@
	$(AR) rcs $@ $^

# libpulsefit.so.VERSION with its soname link and the development link
# libpulsefit.so. -z defs: every symbol it needs comes from LDLIBS.
$(SO): $(LIB_OBJ)
	@mkdir -p $(@D)
	$(CC) $(LDFLAGS) -shared -Wl,-soname,$(SONAME) -Wl,-z,defs -o $@ $^ $(LDLIBS)
	ln -sf $(@F) $(BUILD)/$(SONAME)
	ln -sf $(SONAME) $(BUILD)/libpulsefit.so

$(BIN): $(CLI_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

$(BUILD)/%.o: %.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -c -o $@ $<

$(BUILD)/tests/helpers.o: tests/helpers.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -c -o $@ $<

$(BUILD)/tests/%: tests/%.c $(BUILD)/tests/helpers.o $(LIB)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(BUILD)/tests/helpers.o $(LIB) \
	    $(shell pkg-config --libs cmocka) $(LDLIBS)

# test_alloc_failure only: malloc/calloc/realloc are wrapped so the test can
# fail the k-th allocation (docs/reliability.md), and GSL, inih and libcsv are
# linked statically so that their own allocations go through the wrappers too
# (--wrap rewrites references in objects and archives, not in shared
# libraries). `private`: the prerequisites (libpulsefit.a, helpers.o) are
# built as usual.
$(BUILD)/tests/test_alloc_failure: private LDFLAGS += -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc
$(BUILD)/tests/test_alloc_failure: private LDLIBS := -Wl,-Bstatic -lgsl -lgslcblas -linih -lcsv \
    -Wl,-Bdynamic $(LDLIBS)

$(BUILD)/bench/%: tests/bench/%.c $(LIB)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(LIB) $(LDLIBS)

# Every test binary, then one closing line "N passed, N failed".
test: $(BIN) $(SO) $(TEST_BIN)
	@PULSEFIT=$(abspath $(BIN)) scripts/run-tests.sh $(TEST_BIN)

# The whole suite (and the CLI it runs) under ASan+UBSan, in its own tree
# (build/sanitize, or $(BUILD)/sanitize with BUILD=build/NAME, so engineers
# and CI do not share objects). A sanitizer report exits 99 in the test and
# in the CLI child, so it always fails a test. -Wno-restrict: GCC 12 gives
# false -Wrestrict and -Wformat-truncation positives on snprintf when the
# sanitizers instrument at -O1. fontconfig's process cache is suppressed.
# PF_TEST_LDFLAGS: test_install links a program against the instrumented
# library.
SAN_BUILD ?= $(BUILD)/sanitize
sanitize:
	ASAN_OPTIONS=exitcode=99:detect_leaks=1:abort_on_error=0 \
	UBSAN_OPTIONS=exitcode=99:print_stacktrace=1 \
	LSAN_OPTIONS=suppressions=$(abspath tests/sanitizer/lsan.supp):print_suppressions=0 \
	PF_TEST_LDFLAGS="-fsanitize=address,undefined" \
	$(MAKE) BUILD=$(SAN_BUILD) OPT="-O1 -g -fno-omit-frame-pointer" \
	  EXTRA_CFLAGS="-fsanitize=address,undefined -fno-sanitize-recover=all -Wno-restrict -Wno-format-truncation" \
	  EXTRA_LDFLAGS="-fsanitize=address,undefined" test

valgrind: $(BIN) $(SO) $(TEST_BIN)
	@PULSEFIT=$(abspath $(BIN)) VALGRIND=1 scripts/run-tests.sh $(TEST_BIN)

# libFuzzer harnesses of every reader (tests/fuzz/, docs/reliability.md),
# built with clang in $(FUZZ_BUILD). `make fuzz FUZZ_SECONDS=N` runs each
# target N seconds on its seeds (tests/fuzz/corpus/T) and dictionary; new
# inputs go to $(FUZZ_BUILD)/corpus/T, crashes to $(FUZZ_BUILD)/artifacts/.
# `make fuzz-smoke` is the 30-second run of CI. FUZZ_TARGETS=params runs one.
FUZZ_BUILD   ?= $(BUILD)/fuzz
FUZZ_SECONDS ?= 600
FUZZ_TARGETS ?= params csv sphygmocor wfdb velocity
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=all
FUZZ_BIN     := $(FUZZ_TARGETS:%=$(FUZZ_BUILD)/fuzz_%)

$(FUZZ_BUILD)/libpulsefit.a: FORCE
	$(MAKE) CC=clang BUILD=$(FUZZ_BUILD) OPT="-O1 -g" \
	  EXTRA_CFLAGS="-fsanitize=fuzzer-no-link $(FUZZ_SAN)" $@

$(FUZZ_BUILD)/fuzz_%: tests/fuzz/fuzz_%.c tests/fuzz/fuzz_common.h $(FUZZ_BUILD)/libpulsefit.a
	clang -std=c11 -O1 -g $(WARN) -D_XOPEN_SOURCE=700 -Iinclude -Isrc \
	  -fsanitize=fuzzer $(FUZZ_SAN) -o $@ $< $(FUZZ_BUILD)/libpulsefit.a $(LDLIBS)

fuzz: $(FUZZ_BIN)
	@for t in $(FUZZ_TARGETS); do \
	  mkdir -p $(FUZZ_BUILD)/corpus/$$t $(FUZZ_BUILD)/artifacts; \
	  dict=; [ -f tests/fuzz/$$t.dict ] && dict=-dict=tests/fuzz/$$t.dict; \
	  echo "fuzz: $$t for $(FUZZ_SECONDS) s"; \
	  $(FUZZ_BUILD)/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=10 \
	    -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 $$dict \
	    -artifact_prefix=$(FUZZ_BUILD)/artifacts/$$t- \
	    $(FUZZ_BUILD)/corpus/$$t tests/fuzz/corpus/$$t 2>$(FUZZ_BUILD)/$$t.log \
	  || { tail -40 $(FUZZ_BUILD)/$$t.log; exit 1; }; \
	  grep -E '^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb)' \
	    $(FUZZ_BUILD)/$$t.log; \
	done

fuzz-smoke:
	$(MAKE) fuzz FUZZ_SECONDS=30

# Line and region coverage (llvm-cov) of each reader reached by its corpus
# ($(FUZZ_BUILD)/corpus/T from `make fuzz`, plus the seeds), each input run
# once: the figures of docs/reliability.md.
FUZZ_COV ?= $(BUILD)/fuzz-cov
fuzz-cov:
	$(MAKE) CC=clang BUILD=$(FUZZ_COV) OPT="-O0 -g" \
	  EXTRA_CFLAGS="-fsanitize=fuzzer-no-link -fprofile-instr-generate -fcoverage-mapping" \
	  $(FUZZ_COV)/libpulsefit.a
	@for t in $(FUZZ_TARGETS); do \
	  case $$t in params) f="src/model/params_ini.c src/model/params.c";; \
	    csv) f="src/input/wave_csv.c src/io/csv_io.c src/input/recording.c src/input/beat.c";; \
	    sphygmocor) f="src/input/wave_sphygmocor.c src/io/csv_io.c src/input/recording.c";; \
	    wfdb) f="src/input/wave_wfdb.c src/input/recording.c";; esac; \
	  clang -std=c11 -O0 -g -D_XOPEN_SOURCE=700 -Iinclude -Isrc -fsanitize=fuzzer \
	    -fprofile-instr-generate -fcoverage-mapping -o $(FUZZ_COV)/cov_$$t \
	    tests/fuzz/fuzz_$$t.c $(FUZZ_COV)/libpulsefit.a $(LDLIBS) || exit 1; \
	  mkdir -p $(FUZZ_BUILD)/corpus/$$t; \
	  LLVM_PROFILE_FILE=$(FUZZ_COV)/$$t.profraw $(FUZZ_COV)/cov_$$t -runs=0 \
	    $(FUZZ_BUILD)/corpus/$$t tests/fuzz/corpus/$$t 2>/dev/null || exit 1; \
	  llvm-profdata merge -o $(FUZZ_COV)/$$t.profdata $(FUZZ_COV)/$$t.profraw; \
	  echo "== $$t"; llvm-cov report $(FUZZ_COV)/cov_$$t \
	    -instr-profile=$(FUZZ_COV)/$$t.profdata $$f | cut -c1-200; \
	done

FORCE:

bench: $(BENCH_BIN)
	$(BUILD)/bench/bench_model fits/paper-radial.ini

# Fits: one per beat, median of 3 runs, against 8x the starts (docs/performance.md).
# BENCH_FIT_ARGS=--noprof-only: only the fits without the u_c profile (quick).
SHARED ?= ../shared
PWDB := $(sort $(wildcard $(SHARED)/datasets/raw/pwdb-sample/per_subject/*.csv))
MIMIC_ABP := $(SHARED)/datasets/raw/physionet-mimicdb/041s01_ABP.csv \
             $(SHARED)/datasets/raw/physionet-mimicdb/041s02_ABP.csv \
             $(SHARED)/datasets/raw/physionet-mimicdb/03700181_ABP_0-10s.csv
bench-fit: $(BUILD)/bench/bench_fit
	$(BUILD)/bench/bench_fit 3 $(BENCH_FIT_ARGS) $(addprefix fits/aorta.ini:,$(PWDB)) \
	  $(addprefix fits/radial.ini:,$(MIMIC_ABP))

# The scipy peer (scripts/reference/) against pulsefit on the same beats.
bench-peer: $(BIN)
	scripts/bench-peer.sh

# The search's own benchmark: random beats of each class (1, 2, 3 terms,
# joint pairs), each fitted with the default options and compared with a
# local fit from the truth (docs/validation.md). RECOVER_N cases per class.
RECOVER_N ?= 20
bench-recover: $(BIN)
	$(BIN) recover --random $(RECOVER_N) --terms 1 --seed 1
	$(BIN) recover --random $(RECOVER_N) --terms 2 --seed 1
	$(BIN) recover --random $(RECOVER_N) --terms 3 --seed 1
	$(BIN) recover --random $(RECOVER_N) --terms 2 --pair --seed 1

# The same classes with a 3 cm/s velocity channel at each site (issue 13
# §7; docs/clinical-index.md, "A velocity recording next to the pressure").
bench-recover-velocity: $(BIN)
	$(BIN) recover --random $(RECOVER_N) --terms 1 --velocity-noise 0.03 --seed 1
	$(BIN) recover --random $(RECOVER_N) --terms 2 --velocity-noise 0.03 --seed 1
	$(BIN) recover --random $(RECOVER_N) --terms 2 --pair --velocity-noise 0.03 --seed 1

# Input layer: read + validate + beat-average the 600 s ABP of 03700181.
bench-input: $(BUILD)/bench/bench_input
	$(BUILD)/bench/bench_input ../shared/datasets/raw/physionet-mimicdb/03700181 20

# Batch: N synthetic recordings fitted with -j 1 and -j 2 in one run (files/s,
# speed-up, peak RSS at 50 and N files; docs/scaling.md). REPEAT pairs.
BENCH_BATCH_FILES  ?= 200
BENCH_BATCH_REPEAT ?= 1
.PHONY: bench-batch slurm-selftest
bench-batch: $(BIN)
	tests/bench/bench_batch.sh $(BIN) $(BENCH_BATCH_FILES) $(BENCH_BATCH_REPEAT)

# A one-node Slurm from Debian's slurm-wlm and munge runs a sharded batch as a
# job array and a merge job (root; about 15 s; docs/scaling.md).
slurm-selftest: $(BIN)
	PULSEFIT=$(abspath $(BIN)) scripts/slurm/selftest.sh

# make install [PREFIX=/usr/local] [DESTDIR=]: the binary; libpulsefit.a and
# libpulsefit.so (with its soname link and the development link) with the
# public headers and pulsefit.pc; the man pages pulsefit(1), generated from
# the option tables (pulsefit --man), and pulsefit(3), the API
# (docs/pulsefit.3); the docs in share/doc/pulsefit. It records the folders
# it had to create in share/doc/pulsefit/installed-dirs; make uninstall
# removes every installed file and then those folders (when empty).
PREFIX  ?= /usr/local
HEADERS := $(notdir $(wildcard include/pulsefit/*.h))
DOCS    := README.md $(filter-out %.in,$(wildcard docs/*.md))
FIGURES := $(notdir $(wildcard docs/figures/*))
DOCDIR  := share/doc/pulsefit
INST_DIRS := . bin lib lib/pkgconfig include include/pulsefit share share/man share/man/man1 \
             share/man/man3 share/doc $(DOCDIR) $(DOCDIR)/figures
INST_FILES := bin/pulsefit lib/libpulsefit.a lib/$(notdir $(SO)) lib/$(SONAME) lib/libpulsefit.so \
              lib/pkgconfig/pulsefit.pc share/man/man1/pulsefit.1 share/man/man3/pulsefit.3 \
              $(HEADERS:%=include/pulsefit/%) $(addprefix $(DOCDIR)/,$(notdir $(DOCS))) \
              $(FIGURES:%=$(DOCDIR)/figures/%) $(DOCDIR)/installed-dirs

$(BUILD)/pulsefit.1: $(BIN)
	$(BIN) --man > $@.tmp && mv $@.tmp $@

# pulsefit.pc names PREFIX, so it is written at install time. The libraries
# libpulsefit itself links are private: a shared link needs only -lpulsefit,
# a static one (pkg-config --static) gets them all.
PC_LINES := 'prefix=$(PREFIX)' 'libdir=$${prefix}/lib' 'includedir=$${prefix}/include' \
  '' 'Name: pulsefit' 'Description: quasi-lumped arterial pulse model and fitter' \
  'Version: $(VERSION)' 'Requires.private: $(PKGS)' 'Cflags: -I$${includedir}' \
  'Libs: -L$${libdir} -lpulsefit' 'Libs.private: -lcsv -lm -lpthread'

install: $(BIN) $(LIB) $(SO) $(BUILD)/pulsefit.1
	@d='$(DESTDIR)$(PREFIX)'; new=; \
	for x in $(INST_DIRS); do [ -d "$$d/$$x" ] || new="$$new $$x"; done; \
	install -d $(addprefix $(DESTDIR)$(PREFIX)/,$(INST_DIRS)); \
	for x in $$new; do echo "$$x"; done > "$$d/$(DOCDIR)/installed-dirs.new"; \
	if [ -f "$$d/$(DOCDIR)/installed-dirs" ]; then \
	  cat "$$d/$(DOCDIR)/installed-dirs" >> "$$d/$(DOCDIR)/installed-dirs.new"; fi; \
	sort -u "$$d/$(DOCDIR)/installed-dirs.new" > "$$d/$(DOCDIR)/installed-dirs"; \
	rm -f "$$d/$(DOCDIR)/installed-dirs.new"
	install -m 755 $(BIN) $(DESTDIR)$(PREFIX)/bin/pulsefit
	install -m 644 $(LIB) $(DESTDIR)$(PREFIX)/lib/libpulsefit.a
	install -m 755 $(SO) $(DESTDIR)$(PREFIX)/lib/$(notdir $(SO))
	ln -sf $(notdir $(SO)) $(DESTDIR)$(PREFIX)/lib/$(SONAME)
	ln -sf $(SONAME) $(DESTDIR)$(PREFIX)/lib/libpulsefit.so
	printf '%s\n' $(PC_LINES) > $(DESTDIR)$(PREFIX)/lib/pkgconfig/pulsefit.pc
	chmod 644 $(DESTDIR)$(PREFIX)/lib/pkgconfig/pulsefit.pc
	install -m 644 $(BUILD)/pulsefit.1 $(DESTDIR)$(PREFIX)/share/man/man1/pulsefit.1
	sed 's/@VERSION@/$(VERSION)/' docs/pulsefit.3 > $(DESTDIR)$(PREFIX)/share/man/man3/pulsefit.3
	chmod 644 $(DESTDIR)$(PREFIX)/share/man/man3/pulsefit.3
	install -m 644 include/pulsefit/*.h $(DESTDIR)$(PREFIX)/include/pulsefit/
	install -m 644 $(DOCS) $(DESTDIR)$(PREFIX)/$(DOCDIR)/
	install -m 644 $(addprefix docs/figures/,$(FIGURES)) $(DESTDIR)$(PREFIX)/$(DOCDIR)/figures/

# The recorded folders, deepest first, each only when empty.
uninstall:
	@d='$(DESTDIR)$(PREFIX)'; dirs=; \
	[ -f "$$d/$(DOCDIR)/installed-dirs" ] && dirs=$$(sort -r "$$d/$(DOCDIR)/installed-dirs"); \
	rm -f $(INST_FILES:%=$(DESTDIR)$(PREFIX)/%); \
	for x in $$dirs; do [ "$$x" = . ] && x=; rmdir "$$d/$$x" 2>/dev/null || true; done; \
	for x in $(DOCDIR)/figures $(DOCDIR) include/pulsefit; do rmdir "$$d/$$x" 2>/dev/null || true; done

# Installs only the Debian packages that are missing (apt-get update first).
deps:
	@missing=$$(for p in $(DEB_PKGS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' \
	  || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing:" $$missing; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	  apt-get install -y -qq --no-install-recommends $$missing; \
	else echo "deps: all installed"; fi

demo: deps
	$(MAKE) all
	$(BIN) fit datasets/pwdb_subj0244_aortic_root.csv --params fits/aorta.ini -o $(BUILD)/demo \
	  || [ $$? -eq 4 ]
	@echo "demo outputs (report, fitted parameters, residuals, plot) are in $(BUILD)/demo/"

format:
	clang-format -i $(LIB_SRC) $(CLI_SRC) $(TEST_SRC) include/pulsefit/*.h src/*/*.h

lint: $(LIB) $(SO)
	scripts/check-layers.sh $(BUILD)
	scripts/check-exports.sh $(BUILD)
	cppcheck --quiet --enable=warning,performance,portability --error-exitcode=1 \
	  -Iinclude -Isrc src include
	clang-tidy $(LIB_SRC) $(CLI_SRC) -- $(CFLAGS)

clean:
	rm -rf build

-include $(LIB_OBJ:.o=.d) $(CLI_OBJ:.o=.d)
