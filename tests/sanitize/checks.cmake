# The sanitizer and fuzzing checks of the ordinary tree (included by tests/CMakeLists.txt;
# docs/RELIABILITY.md 7). sanitize_build configures and builds the instrumented tree
# BUILD/sanitize with clang-14 (scripts/build-sanitize.sh: ASan + UBSan, libFuzzer coverage);
# the other entries need it (fixture rubble_sanitize) and run there:
#   sanitize_engine_tests   the reduced engine suite under ASan + UBSan + LeakSanitizer
#   fuzz_seeds              the generated seeds (tests/hostile/make_corpus.py, ordinary rubble)
#   fuzz_regressions        every input of tests/fuzz/regressions/ replayed once
#   fuzz_scene, fuzz_run_file   a bounded libFuzzer session of each target
# Alone: ctest -L 'sanitize|fuzz' --output-on-failure. RUBBLE_FUZZ_SECONDS sets each session's
# length (default 30).
set(_san_dir ${CMAKE_BINARY_DIR}/sanitize)
set(_san_src ${PROJECT_SOURCE_DIR}/tests/sanitize)
set(_fuzz_src ${PROJECT_SOURCE_DIR}/tests/fuzz)
set(RUBBLE_FUZZ_SECONDS 30 CACHE STRING "Seconds of each bounded libFuzzer session in ctest")
set(_san_env
  "ASAN_OPTIONS=detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1"
  "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1"
  "LSAN_OPTIONS=suppressions=${_san_src}/lsan.supp"
  "OMP_NUM_THREADS=2")

add_test(NAME sanitize_build
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/build-sanitize.sh ${_san_dir})
set_tests_properties(sanitize_build PROPERTIES
  FIXTURES_SETUP rubble_sanitize LABELS "sanitize;fuzz" TIMEOUT 1800)

# Left out: the one engine test that runs the rubble binary (none in that tree) and the two
# longest runs (a 3-storey portal frame to failure, 90 s under the sanitizers, and the demo
# collapse, 35 s), whose code the others cover.
add_test(NAME sanitize_engine_tests
  COMMAND ${_san_dir}/tests/rubble_engine_sanitize_tests
          "--gtest_filter=-RunFileTest.RubbleInfo:PortalFrame.StandsWithStrongBeamsAndFailsAtBeamEndsWithWeakOnes:Examples.DemoCollapseEquilibratesAndTheRemovalBreaksElements")
set_tests_properties(sanitize_engine_tests PROPERTIES
  FIXTURES_REQUIRED rubble_sanitize LABELS sanitize TIMEOUT 900 ENVIRONMENT "${_san_env}")

# Made afresh each time (make_corpus.py writes into an empty directory).
add_test(NAME fuzz_seeds
  COMMAND sh -c "rm -rf \"$1\" && exec \"$2\" \"$3\" --rubble \"$4\" --out \"$1\"" fuzz_seeds
          ${_san_dir}/fuzz-seeds ${RUBBLE_TEST_PYTHON}
          ${PROJECT_SOURCE_DIR}/tests/hostile/make_corpus.py $<TARGET_FILE:rubble>)
set_tests_properties(fuzz_seeds PROPERTIES FIXTURES_SETUP rubble_fuzz_seeds LABELS fuzz
  TIMEOUT 300)

foreach(_target scene run_file)
  add_test(NAME fuzz_regressions_${_target}
    COMMAND ${RUBBLE_TEST_PYTHON} ${_fuzz_src}/run_fuzz.py
            --fuzzer ${_san_dir}/tests/fuzz/rubble_fuzz_${_target}
            --replay ${_fuzz_src}/regressions/${_target})
  set_tests_properties(fuzz_regressions_${_target} PROPERTIES
    FIXTURES_REQUIRED rubble_sanitize LABELS "fuzz;sanitize" TIMEOUT 300
    ENVIRONMENT "${_san_env}")
endforeach()

add_test(NAME fuzz_scene
  COMMAND ${RUBBLE_TEST_PYTHON} ${_fuzz_src}/run_fuzz.py
          --fuzzer ${_san_dir}/tests/fuzz/rubble_fuzz_scene --work ${_san_dir}/fuzz-scene
          --time ${RUBBLE_FUZZ_SECONDS} --timeout 5 --dict ${_fuzz_src}/scene.dict --max-len 8192
          --seeds ${PROJECT_SOURCE_DIR}/examples --seeds ${PROJECT_SOURCE_DIR}/tests/hostile/scenes
          --seeds ${_san_dir}/fuzz-seeds/scenes --seeds ${_fuzz_src}/regressions/scene)
add_test(NAME fuzz_run_file
  COMMAND ${RUBBLE_TEST_PYTHON} ${_fuzz_src}/run_fuzz.py
          --fuzzer ${_san_dir}/tests/fuzz/rubble_fuzz_run_file --work ${_san_dir}/fuzz-run-file
          --time ${RUBBLE_FUZZ_SECONDS} --timeout 5 --max-len 262144
          --seeds ${_san_dir}/fuzz-seeds/runs --seeds ${_fuzz_src}/regressions/run_file)
set_tests_properties(fuzz_scene fuzz_run_file PROPERTIES
  FIXTURES_REQUIRED "rubble_sanitize;rubble_fuzz_seeds" LABELS fuzz
  TIMEOUT 600 ENVIRONMENT "${_san_env}")
