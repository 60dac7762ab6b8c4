# libFuzzer targets (RUBBLE_FUZZ, clang): the scene reader and the run-file reader, each linked
# with the instrumented engine. Run them through run_fuzz.py (a bounded session, or a replay of
# tests/fuzz/regressions/TARGET/); docs/RELIABILITY.md 7 has a longer session by hand.
foreach(_target scene run_file)
  add_executable(rubble_fuzz_${_target} ${_target}_fuzz.cpp)
  target_link_libraries(rubble_fuzz_${_target} PRIVATE rubble::engine rubble_warnings)
  target_link_options(rubble_fuzz_${_target} PRIVATE -fsanitize=fuzzer)
endforeach()
