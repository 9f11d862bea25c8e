# reliability.mk - fuzzing and valgrind targets (docs/reliability.md).
#
#   make fuzz        build the libFuzzer targets (clang, ASan + UBSan) in build-fuzz/,
#                    run each for FUZZ_SECONDS (default 120), merge new coverage into
#                    tests/fuzz/corpus_*/, keep crash inputs there (replayed by make check)
#   make fuzz-build  only build them
#   make valgrind    every stage of the pipeline on a small synthetic session under
#                    valgrind (memcheck, full leak check, non-zero exit on any error);
#                    VALGRIND_SESSION=DIR runs it on that session instead (e.g.
#                    sample_data/GP-001, which takes hours under valgrind)

FUZZ_SECONDS ?= 120
FUZZ_BUILD := build-fuzz
FUZZ_CC ?= clang
FUZZ_SAN := -fsanitize=address,undefined -fno-sanitize-recover=undefined
FUZZ_TARGETS := manifest points record model uff modes_json fit_json diag_json acq_json
# fuzz_uff.c and corpus_uff/ belong to the UFF reader; its dataset-focused
# seeds and findings from this target live in corpus_uff_ds/.
FUZZ_CORPUS_manifest := tests/fuzz/corpus_manifest
FUZZ_CORPUS_points := tests/fuzz/corpus_points
FUZZ_CORPUS_record := tests/fuzz/corpus_record
FUZZ_CORPUS_model := tests/fuzz/corpus_model
FUZZ_CORPUS_uff := tests/fuzz/corpus_uff_ds
FUZZ_CORPUS_modes_json := tests/fuzz/corpus_modes_json
FUZZ_CORPUS_fit_json := tests/fuzz/corpus_fit_json
FUZZ_CORPUS_diag_json := tests/fuzz/corpus_diag_json
FUZZ_CORPUS_acq_json := tests/fuzz/corpus_acq_json
FUZZ_SEEDS_uff := tests/fuzz/corpus_uff

.PHONY: fuzz fuzz-build fuzz-lib valgrind

fuzz-lib:
	@sh mk/deps.sh --tests
	@command -v $(FUZZ_CC) >/dev/null || { echo "fuzz: needs clang (apt-get install clang)"; exit 1; }
	@$(MAKE) --no-print-directory BUILD=$(FUZZ_BUILD) CC=$(FUZZ_CC) \
	    OPT="-O1 -g -fno-omit-frame-pointer $(FUZZ_SAN) -fsanitize=fuzzer-no-link" \
	    $(FUZZ_BUILD)/libema.a

fuzz-build: fuzz-lib
	@for t in $(FUZZ_TARGETS); do \
	    echo "fuzz: build $(FUZZ_BUILD)/fuzz_$$t"; \
	    $(FUZZ_CC) $(CPPFLAGS) -std=c11 -O1 -g -fno-omit-frame-pointer $(FUZZ_SAN) \
	        -fsanitize=fuzzer $(PKG_CFLAGS) tests/fuzz/fuzz_$$t.c $(FUZZ_BUILD)/libema.a \
	        $(PKG_LIBS) -o $(FUZZ_BUILD)/fuzz_$$t || exit 1; \
	done

# New inputs go to a scratch corpus first; -merge=1 then adds to the
# repository corpus only those that reach new code, so it stays small.
fuzz: fuzz-build
	@for t in $(FUZZ_TARGETS); do \
	    case $$t in \
	    manifest) c=$(FUZZ_CORPUS_manifest) s= ;; points) c=$(FUZZ_CORPUS_points) s= ;; \
	    record) c=$(FUZZ_CORPUS_record) s= ;; model) c=$(FUZZ_CORPUS_model) s= ;; \
	    uff) c=$(FUZZ_CORPUS_uff) s=$(FUZZ_SEEDS_uff) ;; \
	    modes_json) c=$(FUZZ_CORPUS_modes_json) s= ;; \
	    fit_json) c=$(FUZZ_CORPUS_fit_json) s= ;; diag_json) c=$(FUZZ_CORPUS_diag_json) s= ;; \
	    acq_json) c=$(FUZZ_CORPUS_acq_json) s= ;; esac; \
	    len=65536; [ $$t = diag_json ] && len=131072; \
	    w=$(FUZZ_BUILD)/new_$$t; mkdir -p $$w $$c; \
	    echo "fuzz: $$t for $(FUZZ_SECONDS) s (corpus $$c $$s)"; \
	    ASAN_OPTIONS=detect_leaks=1 LSAN_OPTIONS=suppressions=tests/fuzz/lsan.supp \
	        $(FUZZ_BUILD)/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) \
	        -timeout=10 -rss_limit_mb=2048 -max_len=$$len -print_final_stats=1 \
	        -artifact_prefix=$$c/crash- $$w $$c $$s \
	        >$(FUZZ_BUILD)/fuzz_$$t.log 2>&1; rc=$$?; \
	    grep -E '^stat::number_of_executed_units|^stat::peak_rss_mb|^==[0-9]+==ERROR|SUMMARY' \
	        $(FUZZ_BUILD)/fuzz_$$t.log | sed "s/^/fuzz: $$t: /"; \
	    $(FUZZ_BUILD)/fuzz_$$t -merge=1 $$c $$w >$(FUZZ_BUILD)/merge_$$t.log 2>&1; \
	    echo "fuzz: $$t exit $$rc, corpus $$(ls $$c | wc -l) files"; \
	    [ $$rc -eq 0 ] || fail=1; \
	done; [ -z "$$fail" ] || { echo "fuzz: crash inputs in tests/fuzz/corpus_*/crash-*"; exit 1; }

# The default session: `ema synth` (no hidden effect) cut to the body points,
# the distal and proximal leg points and the claws (26 measured points; the
# records of the others are left as strays, which acquire notes and skips).
# The run takes about 30 times its native CPU time (~20 s) under memcheck.
VALGRIND_SESSION ?=
VALGRIND_DIR := build/valgrind
VALGRIND := valgrind --error-exitcode=99 --leak-check=full \
    --errors-for-leak-kinds=definite,indirect --show-leak-kinds=definite,indirect \
    --track-origins=yes -q
valgrind: all
	@command -v valgrind >/dev/null || { echo "valgrind: apt-get install valgrind"; exit 1; }
	@rm -rf $(VALGRIND_DIR) && mkdir -p $(VALGRIND_DIR)
	@s="$(VALGRIND_SESSION)"; \
	if [ -z "$$s" ]; then \
	    s=$(VALGRIND_DIR)/session; \
	    $(EMA_BIN) synth --cause none --seed 3 -o $$s 2>/dev/null || exit 1; \
	    awk -F, 'NR == 1 || $$1 ~ /^(K[0-4]|L[0-4]|[A-H][015])$$/' $$s/points.csv > $$s/p.csv && \
	    mv $$s/p.csv $$s/points.csv || exit 1; \
	fi; \
	echo "valgrind: $(EMA_BIN) run $$s (memcheck, full leak check)"; \
	$(VALGRIND) --log-file=$(VALGRIND_DIR)/memcheck.log $(EMA_BIN) --quiet run $$s \
	    -o $(VALGRIND_DIR)/out; rc=$$?; \
	cat $(VALGRIND_DIR)/memcheck.log; \
	if [ $$rc -eq 0 ]; then echo "valgrind: no errors, no leaks"; \
	else echo "valgrind: exit $$rc (99: memcheck errors, see $(VALGRIND_DIR)/memcheck.log)"; \
	    exit 1; fi

# Allocation-failure injection (tests/alloc/): ema built with AddressSanitizer
# and tests/alloc/failalloc.c, every allocating call of ema's own code
# wrapped (-Wl,--wrap) plus jansson's allocator, then every stage run once
# per allocation point with that allocation failing, on a small synthetic
# session (ALLOC_POINTS: the body, the leg tips and roots, 26 measured
# points, 78 records; fit on 24 lines, 10 iterations, one start; diagnose
# on 8 lines, 2 iterations, one thread).  ALLOC_STAGES picks stages,
# EMA_ALLOC_JOBS runs in parallel.
ALLOC_BUILD := build-asan
ALLOC_OPT := -O1 -g -fsanitize=address -fno-omit-frame-pointer
ALLOC_WRAP := malloc calloc realloc strdup fopen opendir open_memstream fftw_malloc \
    fftw_plan_dft_r2c_1d fftw_plan_dft_c2r_1d gsl_vector_alloc gsl_matrix_alloc \
    gsl_multifit_nlinear_alloc gsl_qrng_alloc gsl_rng_alloc sf_open
ALLOC_POINTS ?= ^(K[0-4]|L[0-4]|[A-H][015])$$
ALLOC_STAGES ?= acquire identify fit diagnose report
ALLOC_DIR := $(ALLOC_BUILD)/allocfail

.PHONY: allocfail allocfail-build
allocfail-build:
	@sh mk/deps.sh --tests
	@$(MAKE) --no-print-directory BUILD=$(ALLOC_BUILD) -j$(NPROC) OPT="$(ALLOC_OPT)" \
	    $(ALLOC_BUILD)/ema $(ALLOC_BUILD)/libema.a
	$(CC) $(CPPFLAGS) -std=c11 $(ALLOC_OPT) $(WARN) $(PKG_CFLAGS) -c tests/alloc/failalloc.c \
	    -o $(ALLOC_BUILD)/failalloc.o
	$(CC) $(ALLOC_OPT) -no-pie -o $(ALLOC_BUILD)/ema-failalloc $(CLI_SRC:%.c=$(ALLOC_BUILD)/%.o) \
	    $(ALLOC_BUILD)/failalloc.o $(ALLOC_BUILD)/libema.a $(PKG_LIBS) \
	    $(foreach s,$(ALLOC_WRAP),-Wl,--wrap=$(s))

allocfail: allocfail-build
	@rm -rf $(ALLOC_DIR) && mkdir -p $(ALLOC_DIR)
	@s=$(ALLOC_DIR)/session; \
	ASAN_OPTIONS=detect_leaks=0 $(ALLOC_BUILD)/ema synth --cause none --seed 3 -o $$s 2>/dev/null || exit 1; \
	awk -F, 'NR == 1 || $$1 ~ /$(ALLOC_POINTS)/' $$s/points.csv > $$s/p.csv && \
	    mv $$s/p.csv $$s/points.csv || exit 1; \
	for f in $$s/records/*; do p=$$(basename $$f); p=$${p%%_*}; \
	    grep -q "^$$p," $$s/points.csv || rm -f $$f; done; \
	sh tests/alloc/run.sh $(ALLOC_BUILD)/ema-failalloc $$s $(ALLOC_DIR)/work $(ALLOC_STAGES)
