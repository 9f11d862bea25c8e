# Makefile - builds libema (one small library per stage), the `ema` front
# end, the tests and the benchmarks.  Plain make; flags from pkg-config.
#
#   make            build ./ema
#   make demo       install missing packages, build, run the pipeline on sample_data/GP-001
#   make check      install missing packages, build, run every test
#   make bench      benchmark figures for each stage on GP-001
#   make install    PREFIX=/usr/local DESTDIR=

PREFIX ?= /usr/local
DESTDIR ?=
CC ?= cc
BUILD ?= build
OPT ?= -O2 -g
VERSION := $(shell sed -n 's/^#define EMA_VERSION "\(.*\)"/\1/p' cli/cli.h)
PKGS := fftw3 sndfile inih jansson gsl lapacke

MODULES := common acquisition identify model fit synth cues report
WARN := -Wall -Wextra -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wpointer-arith \
        -Wformat=2 -Wundef
CPPFLAGS += $(addprefix -I,$(MODULES)) -D_GNU_SOURCE
CFLAGS += -std=c11 $(OPT) $(WARN) -MMD -MP
PKG_CFLAGS = $(shell pkg-config --cflags $(PKGS))
# GSL gets its CBLAS from the system BLAS (also LAPACK's): GSL's own reference
# CBLAS spent half of each fit forming J^T J.
PKG_LIBS = $(filter-out -lgslcblas,$(shell pkg-config --libs $(PKGS))) -llapack -lblas -lm -lpthread \
           $(OPENBLAS_RPATH)
# BLAS and LAPACK from Debian's OpenBLAS (pthread build; mk/deps.sh installs
# it) whatever the libblas.so.3 / liblapack.so.3 alternatives point at: the
# programs find both sonames in its folder first.  The fits spend about half
# their time in BLAS (J^T J, J^T r, norms, the triangular solves of the FRFs),
# where the reference implementation is slow.  common/ema_pool.c keeps every
# BLAS call on its caller's thread (the pool owns the cores).  Not the serial
# build: it is not safe to call from two threads at once (the same diagnosis
# came out different from run to run on two threads).
comma := ,
OPENBLAS_DIR := $(wildcard /usr/lib/$(shell $(CC) -print-multiarch 2>/dev/null)/openblas-pthread)
OPENBLAS_RPATH := $(if $(OPENBLAS_DIR),-Wl$(comma)-rpath$(comma)$(OPENBLAS_DIR))

LIB_SRC := $(foreach m,$(MODULES),$(wildcard $(m)/*.c))
LIB_OBJ := $(LIB_SRC:%.c=$(BUILD)/%.o)
LIB := $(BUILD)/libema.a
CLI_SRC := $(wildcard cli/*.c)
CLI_OBJ := $(CLI_SRC:%.c=$(BUILD)/%.o)
TESTLIB_SRC := $(wildcard tests/lib/*.c)
TESTLIB_OBJ := $(TESTLIB_SRC:%.c=$(BUILD)/%.o)
TEST_SRC := $(wildcard tests/test_*.c)
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
# check-long only programs (tests/run.sh runs them when EMA_LONG asks)
LONG_SRC := $(wildcard tests/long_*.c)
LONG_BIN := $(LONG_SRC:tests/%.c=$(BUILD)/tests/%)
# The independent test truth (tests/truth/): its own program, sharing no code
# with libema, so it links none of it.
TRUTH_SRC := $(wildcard tests/truth/*.c)
TRUTH_OBJ := $(TRUTH_SRC:%.c=$(BUILD)/%.o)
TRUTHGEN := $(BUILD)/tests/truthgen
BENCH_SRC := $(wildcard bench/bench_*.c)
BENCH_BIN := $(BENCH_SRC:bench/%.c=$(BUILD)/bench/%)
EMA_BIN := $(BUILD)/ema

.SECONDARY:
.PHONY: all deps demo check check-long tests bench install uninstall clean asan ubsan \
        headers
all: $(EMA_BIN) ema

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) $(PKG_CFLAGS) -c $< -o $@

# The report's script goes into the program as one C string.
$(BUILD)/gen/rpt_page_js.h: report/rpt_page.js
	@mkdir -p $(dir $@)
	{ echo 'static const char rpt_page_js[] ='; \
	  sed -e 's/\\/\\\\/g' -e 's/"/\\"/g' -e 's/^/"/' -e 's/$$/\\n"/' $<; echo ';'; } > $@
$(BUILD)/report/rpt_live.o: $(BUILD)/gen/rpt_page_js.h
CPPFLAGS += -I$(BUILD)/gen

$(LIB): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	ar rcs $@ $^

$(EMA_BIN): $(CLI_OBJ) $(LIB)
	$(CC) $(CFLAGS) -o $@ $(CLI_OBJ) $(LIB) $(PKG_LIBS)

# The spec runs ./ema from the repository root.
ema: $(EMA_BIN)
	cp $(EMA_BIN) $@

$(BUILD)/tests/%: $(BUILD)/tests/%.o $(TESTLIB_OBJ) $(LIB)
	$(CC) $(CFLAGS) -o $@ $< $(TESTLIB_OBJ) $(LIB) $(PKG_LIBS)

$(BUILD)/bench/%: $(BUILD)/bench/%.o $(LIB)
	$(CC) $(CFLAGS) -o $@ $< $(LIB) $(PKG_LIBS)

$(TRUTHGEN): $(TRUTH_OBJ)
	$(CC) $(CFLAGS) -o $@ $(TRUTH_OBJ) $(PKG_LIBS)

tests: $(TEST_BIN) $(LONG_BIN) $(EMA_BIN) $(TRUTHGEN)

deps:
	@sh mk/deps.sh

NPROC := $(shell nproc 2>/dev/null || echo 1)

demo:
	@$(MAKE) --no-print-directory deps
	@$(MAKE) --no-print-directory -j$(NPROC) all
	sh mk/demo.sh ./ema sample_data/GP-001 out/GP-001

check:
	@sh mk/deps.sh --tests
	@$(MAKE) --no-print-directory -j$(NPROC) all tests
	@EMA_BIN=$(EMA_BIN) sh tests/run.sh $(BUILD)

check-long:
	@sh mk/deps.sh --long
	@$(MAKE) --no-print-directory -j$(NPROC) all tests
	@EMA_LONG=1 EMA_BIN=$(EMA_BIN) sh tests/run.sh $(BUILD)
	@$(MAKE) --no-print-directory allocfail

bench:
	@$(MAKE) --no-print-directory deps
	@$(MAKE) --no-print-directory all $(BENCH_BIN)
	@sh bench/run.sh $(BUILD) ./ema sample_data/GP-001

# The sanitizer builds live in their own folders and run the whole suite.
asan:
	@sh mk/deps.sh --tests
	@$(MAKE) --no-print-directory BUILD=build-asan \
	    -j$(NPROC) OPT="-O1 -g -fsanitize=address -fno-omit-frame-pointer" \
	    $(BUILD_ASAN_TARGETS)
	@ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 EMA_TEST_TIMEOUT=5400 EMA_BIN=build-asan/ema \
	    sh tests/run.sh build-asan

ubsan:
	@sh mk/deps.sh --tests
	@$(MAKE) --no-print-directory BUILD=build-ubsan \
	    -j$(NPROC) OPT="-O1 -g -fsanitize=undefined -fno-sanitize-recover=undefined" \
	    $(BUILD_UBSAN_TARGETS)
	@UBSAN_OPTIONS=print_stacktrace=1 EMA_TEST_TIMEOUT=5400 EMA_BIN=build-ubsan/ema \
	    sh tests/run.sh build-ubsan

BUILD_ASAN_TARGETS = build-asan/ema $(TEST_SRC:tests/%.c=build-asan/tests/%) build-asan/tests/truthgen
BUILD_UBSAN_TARGETS = build-ubsan/ema $(TEST_SRC:tests/%.c=build-ubsan/tests/%) build-ubsan/tests/truthgen

# Headers of the installed API, and the internal ones: a module's internals
# (struct layouts, helpers shared by its own files, routines exposed for its
# tests) are named *_impl.h or listed here; they are not installed and no
# public header includes them (test_install compiles every installed header
# against the installed folder alone).  Every public header compiles on its
# own as strict C99.
INTERNAL_HEADERS := $(foreach m,$(MODULES),$(wildcard $(m)/*_impl.h)) \
    common/uff_lex.h common/uff_read_58.h \
    identify/idf_lscf.h identify/idf_lsfd.h identify/idf_select.h identify/idf_mle.h \
    identify/idf_refine.h report/plot.h \
    report/rpt_int.h
PUBLIC_HEADERS := $(filter-out $(INTERNAL_HEADERS),$(foreach m,$(MODULES),$(wildcard $(m)/*.h)))
headers:
	@for h in $(PUBLIC_HEADERS); do \
	    printf '#include "%s"\n' "$$h" | \
	    $(CC) -std=c99 -pedantic -Wall -Wextra -Werror $(CPPFLAGS) $(PKG_CFLAGS) -x c -fsyntax-only - \
	    || { echo "headers: $$h does not compile alone as C99"; exit 1; }; \
	done; echo "headers: $(words $(PUBLIC_HEADERS)) public headers compile alone as C99"

install: all
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/lib/pkgconfig \
	    $(DESTDIR)$(PREFIX)/include/ema $(DESTDIR)$(PREFIX)/share/man/man1
	install -m 755 $(EMA_BIN) $(DESTDIR)$(PREFIX)/bin/ema
	install -m 644 $(LIB) $(DESTDIR)$(PREFIX)/lib/libema.a
	install -m 644 $(PUBLIC_HEADERS) $(DESTDIR)$(PREFIX)/include/ema/
	sed -e 's|@VERSION@|$(VERSION)|' -e 's|@REQUIRES@|$(PKGS)|' \
	    mk/ema.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/ema.pc
	install -m 644 docs/ema.1 $(DESTDIR)$(PREFIX)/share/man/man1/ema.1

uninstall:
	rm -f $(DESTDIR)$(PREFIX)/bin/ema $(DESTDIR)$(PREFIX)/lib/libema.a \
	    $(DESTDIR)$(PREFIX)/lib/pkgconfig/ema.pc $(DESTDIR)$(PREFIX)/share/man/man1/ema.1
	rm -rf $(DESTDIR)$(PREFIX)/include/ema

clean:
	rm -rf build build-asan build-ubsan ema out

-include $(LIB_OBJ:.o=.d) $(CLI_OBJ:.o=.d) $(TESTLIB_OBJ:.o=.d) $(TEST_BIN:=.d) $(LONG_BIN:=.d) \
         $(BENCH_BIN:=.d) $(TRUTH_OBJ:.o=.d)

# Fragments for extra targets (fuzzing, valgrind, ...) live in mk/*.mk.
-include $(wildcard mk/*.mk)
