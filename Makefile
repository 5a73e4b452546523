# pulsefit: one GNU Makefile. Build output goes in $(BUILD) (build/ by default).
#
#   make            library + CLI           make test      every test
#   make demo       deps, build, example    make sanitize  tests under ASan+UBSan
#   make valgrind   tests under memcheck    make bench     forward-model benchmark
#   make deps       apt-get what is missing make lint      cppcheck + clang-tidy

BUILD   ?= build
CC      ?= gcc
PKGS    := gsl nlopt inih libcjson plplot nettle
DEB_PKGS := libgsl-dev libnlopt-dev libcsv-dev libcmocka-dev libinih-dev \
            libcjson-dev libplplot-dev plplot-driver-cairo pkg-config \
            python3-scipy python3-numpy nettle-dev

OPT     ?= -O2 -g
WARN    := -Wall -Wextra -Werror -Wpedantic -Wshadow -Wstrict-prototypes \
           -Wmissing-prototypes
CFLAGS  += -std=c11 $(OPT) $(WARN) -MMD -MP -D_XOPEN_SOURCE=700 \
           -Iinclude -Isrc $(shell pkg-config --cflags $(PKGS) 2>/dev/null) \
           $(EXTRA_CFLAGS)
LDLIBS  += $(shell pkg-config --libs $(PKGS) 2>/dev/null) -lcsv -lm -lpthread
LDFLAGS += $(EXTRA_LDFLAGS)

LIB_SRC  := $(sort $(wildcard src/*.c))
CLI_SRC  := $(sort $(wildcard src/cli/*.c))
TEST_SRC := $(sort $(wildcard tests/test_*.c))
BENCH_SRC := $(sort $(wildcard tests/bench/bench_*.c))

LIB_OBJ  := $(LIB_SRC:%.c=$(BUILD)/%.o)
CLI_OBJ  := $(CLI_SRC:%.c=$(BUILD)/%.o)
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
BENCH_BIN := $(BENCH_SRC:tests/bench/%.c=$(BUILD)/bench/%)
LIB      := $(BUILD)/libpulsefit.a
BIN      := $(BUILD)/pulsefit

.PHONY: all test sanitize valgrind demo deps bench bench-input clean format lint install uninstall
all: $(BIN)

$(LIB): $(LIB_OBJ)
	@mkdir -p $(@D)
	$(AR) rcs $@ $^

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

$(BUILD)/bench/%: tests/bench/%.c $(LIB)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(LIB) $(LDLIBS)

# Every test binary, then one closing line "N passed, N failed".
test: $(BIN) $(TEST_BIN)
	@PULSEFIT=$(abspath $(BIN)) scripts/run-tests.sh $(TEST_BIN)

sanitize:
	$(MAKE) BUILD=build/sanitize OPT="-O1 -g -fno-omit-frame-pointer" \
	  EXTRA_CFLAGS="-fsanitize=address,undefined -fno-sanitize-recover=all" \
	  EXTRA_LDFLAGS="-fsanitize=address,undefined" test

valgrind: $(BIN) $(TEST_BIN)
	@PULSEFIT=$(abspath $(BIN)) VALGRIND=1 scripts/run-tests.sh $(TEST_BIN)

bench: $(BENCH_BIN)
	$(BUILD)/bench/bench_model fits/paper-radial.ini

# Input layer: read + validate + beat-average the 600 s ABP of 03700181.
bench-input: $(BUILD)/bench/bench_input
	$(BUILD)/bench/bench_input ../shared/datasets/raw/physionet-mimicdb/03700181 20

# make install [PREFIX=/usr/local] [DESTDIR=]: the binary, libpulsefit.a with
# the public headers and pulsefit.pc, and the man page generated from the
# option tables (pulsefit --man). make uninstall removes exactly those.
PREFIX  ?= /usr/local
VERSION := $(shell sed -n 's/^\#define PF_VERSION "\(.*\)"/\1/p' src/cli/cli.h)
HEADERS := $(notdir $(wildcard include/pulsefit/*.h))
INST_FILES := bin/pulsefit lib/libpulsefit.a lib/pkgconfig/pulsefit.pc \
              share/man/man1/pulsefit.1 $(HEADERS:%=include/pulsefit/%)

$(BUILD)/pulsefit.1: $(BIN)
	$(BIN) --man > $@.tmp && mv $@.tmp $@

# pulsefit.pc names PREFIX, so it is written at install time.
PC_LINES := 'prefix=$(PREFIX)' 'libdir=$${prefix}/lib' 'includedir=$${prefix}/include' \
  '' 'Name: pulsefit' 'Description: quasi-lumped arterial pulse model and fitter' \
  'Version: $(VERSION)' 'Requires: $(PKGS)' 'Cflags: -I$${includedir}' \
  'Libs: -L$${libdir} -lpulsefit -lcsv -lm -lpthread'

install: $(BIN) $(LIB) $(BUILD)/pulsefit.1
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/lib/pkgconfig \
	  $(DESTDIR)$(PREFIX)/include/pulsefit $(DESTDIR)$(PREFIX)/share/man/man1
	install -m 755 $(BIN) $(DESTDIR)$(PREFIX)/bin/pulsefit
	install -m 644 $(LIB) $(DESTDIR)$(PREFIX)/lib/libpulsefit.a
	printf '%s\n' $(PC_LINES) > $(DESTDIR)$(PREFIX)/lib/pkgconfig/pulsefit.pc
	chmod 644 $(DESTDIR)$(PREFIX)/lib/pkgconfig/pulsefit.pc
	install -m 644 $(BUILD)/pulsefit.1 $(DESTDIR)$(PREFIX)/share/man/man1/pulsefit.1
	install -m 644 include/pulsefit/*.h $(DESTDIR)$(PREFIX)/include/pulsefit/

uninstall:
	rm -f $(INST_FILES:%=$(DESTDIR)$(PREFIX)/%)
	-rmdir $(DESTDIR)$(PREFIX)/include/pulsefit 2>/dev/null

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
	@mkdir -p $(BUILD)/demo
	$(BIN) model fits/paper-radial.ini -o $(BUILD)/demo/paper-radial.csv --summary
	@echo "wrote $(BUILD)/demo/paper-radial.csv"

format:
	clang-format -i $(LIB_SRC) $(CLI_SRC) $(TEST_SRC) include/pulsefit/*.h src/*.h

lint:
	cppcheck --quiet --enable=warning,performance,portability --error-exitcode=1 \
	  -Iinclude -Isrc src include
	clang-tidy $(LIB_SRC) $(CLI_SRC) -- $(CFLAGS)

clean:
	rm -rf build

-include $(LIB_OBJ:.o=.d) $(CLI_OBJ:.o=.d)
