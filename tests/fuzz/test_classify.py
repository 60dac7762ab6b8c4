#!/usr/bin/env python3
"""run_fuzz.py's classification of a finding by its sanitizer report: a fault inside Debian's
HDF5 library is 'hdf5' (listed, does not fail the run), whatever sanitizer or glibc frames sit
above it; a fault with one of rubble's frames first is 'ours'. The reports are trimmed copies
of real ones (the first: CI rehearsal of 2026-12-17, a SEGV in glibc's AVX-512 memcpy called by
H5Aexists, which the classifier once took for ours and so failed the fuzz run).

    test_classify.py
"""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import run_fuzz  # noqa: E402

GLIBC_MEMCPY_IN_HDF5 = """\
==22556==ERROR: AddressSanitizer: SEGV on unknown address 0x616000010a18 (pc 0x7fb734f8b870 bp 0x7fff12893590 sp 0x7fff12892d48 T0)
==22556==The signal is caused by a READ memory access.
    #0 0x7fb734f8b870 in __memcpy_avx512_unaligned_erms string/../sysdeps/x86_64/multiarch/memmove-vec-unaligned-erms.S:350
    #1 0x55d265696627 in __interceptor_memcpy (/ci/build/sanitize/tests/fuzz/rubble_fuzz_run_file+0x9d627) (BuildId: efe7)
    #2 0x7fb735790f18  (/lib/x86_64-linux-gnu/libhdf5_serial.so.103+0x190f18) (BuildId: e923)
    #3 0x7fb7357b4ca4 in H5O__msg_iterate_real (/lib/x86_64-linux-gnu/libhdf5_serial.so.103+0x1b4ca4) (BuildId: e923)
    #5 0x7fb73565c350 in H5Aexists (/lib/x86_64-linux-gnu/libhdf5_serial.so.103+0x5c350) (BuildId: e923)
    #6 0x55d2657770b2 in rubble::h5::ReadAttribute(long, std::string const&) /ci/engine/src/hdf5_util.cpp:182:7
"""

INTERCEPTOR_IN_HDF5 = """\
==1==ERROR: AddressSanitizer: heap-buffer-overflow on address 0x6100000000f8 at pc 0x5585dc327060
READ of size 8 at 0x6100000000f8 thread T0
    #0 0x5585dc32705f in __interceptor_strcmp (/ci/build/sanitize/tests/fuzz/rubble_fuzz_run_file+0x9d05f)
    #1 0x7fb735790f18  (/lib/x86_64-linux-gnu/libhdf5_serial.so.103+0x190f18)
    #2 0x55d2657770b2 in rubble::h5::Describe(long, std::string const&) /ci/engine/src/hdf5_util.cpp:120:9
"""

OURS_UNDER_GLIBC = """\
==7==ERROR: AddressSanitizer: heap-buffer-overflow on address 0x602000000010 at pc 0x1
WRITE of size 24 at 0x602000000010 thread T0
    #0 0x7fb734f8b870 in __memmove_avx_unaligned_erms string/../sysdeps/x86_64/multiarch/memmove-vec-unaligned-erms.S:317
    #1 0x55d265696627 in __interceptor_memcpy (/ci/build/sanitize/tests/fuzz/rubble_fuzz_run_file+0x9d627)
    #2 0x55d26574eda9 in rubble::RunReader::Impl::ReadFrame(long) /ci/engine/src/run_reader.cpp:230:20
    #3 0x7fb735790f18  (/lib/x86_64-linux-gnu/libhdf5_serial.so.103+0x190f18)
"""

OURS_FIRST = """\
/ci/engine/src/scene_io.cpp:88:12: runtime error: signed integer overflow: 2147483647 + 1
    #0 0x55d26573c7da in rubble::ParseScene(std::string const&) /ci/engine/src/scene_io.cpp:88:12
    #1 0x7fb73565c350 in H5Aexists (/lib/x86_64-linux-gnu/libhdf5_serial.so.103+0x5c350)
"""


def main():
    cases = [("glibc memcpy above HDF5", GLIBC_MEMCPY_IN_HDF5, "hdf5"),
             ("interceptor above HDF5", INTERCEPTOR_IN_HDF5, "hdf5"),
             ("glibc memmove above rubble", OURS_UNDER_GLIBC, "ours"),
             ("rubble's frame first", OURS_FIRST, "ours")]
    failed = 0
    for name, report, want in cases:
        got = run_fuzz.classify_report(report)
        if got != want:
            print(f"test_classify: {name}: classified '{got}', expected '{want}'")
            failed += 1
    if failed:
        sys.exit(1)
    print(f"test_classify: {len(cases)} reports classified as expected")


if __name__ == "__main__":
    main()
