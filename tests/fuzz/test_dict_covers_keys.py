#!/usr/bin/env python3
"""Every key the scene reader accepts, and every enumerated string value it names in an
error, is in the scene fuzzer's dictionary (tests/fuzz/scene.dict), so the fuzzer reaches the
code behind each key. Reads engine/scenefile/src/scene_io.cpp: the brace lists of its
CheckKeys calls (with RUBBLE_MATERIAL_KEYS expanded) and its `expected "a" or "b"` messages;
and engine/records/include/rubble/engine/scene.hpp: the rows of kContactKeys (a
ContactCoefficients row is NAME and NAME_ground, unless one_key) and the names of every
EnumNames.

    test_dict_covers_keys.py --source REPO
"""
import argparse
import pathlib
import re
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", required=True, help="repository root")
    a = ap.parse_args()
    root = pathlib.Path(a.source)
    code = (root / "engine/scenefile/src/scene_io.cpp").read_text()
    macro = re.search(r"#define RUBBLE_MATERIAL_KEYS\s*\\\s*\n(.*)\n", code)
    if not macro:
        sys.exit("scene_io.cpp: no RUBBLE_MATERIAL_KEYS definition")
    code = code.replace("RUBBLE_MATERIAL_KEYS", macro.group(1))
    keys = set()
    for m in re.finditer(r"\.CheckKeys\(", code):
        brace = code.find("{", m.end())
        if brace < 0 or brace > code.index(";", m.end()):
            continue  # a list built elsewhere (kContactKeys, below)
        end = code.index("}", brace)
        keys.update(re.findall(r'"([^"\\]*)"', code[brace:end]))
    values = set()
    for m in re.finditer(r'expected (\\"[^"]*\\"(?: or \\"[^"]*\\")+)', code):
        values.update(re.findall(r'\\"([^"\\]*)\\"', m.group(1)))
    header = (root / "engine/records/include/rubble/engine/scene.hpp").read_text()
    table = re.search(r"kContactKeys\[\] = \{(.*?)\n\};", header, re.S)
    if not table:
        sys.exit("scene.hpp: no kContactKeys table")
    for row in re.finditer(r'\{(?:\.name = )?"([^"]+)", (?:\.member = )?&(\w+)::[^\n]*',
                           table.group(1)):
        keys.add(row.group(1))
        if row.group(2) == "ContactCoefficients" and "one_key" not in row.group(0):
            keys.add(row.group(1) + "_ground")
    for names in re.finditer(r"struct EnumNames<\w+> \{\s*static constexpr const char\* names\[\] = "
                             r"\{([^}]*)\}", header):
        values.update(re.findall(r'"([^"\\]*)"', names.group(1)))
    if len(keys) < 50:
        sys.exit(f"scene_io.cpp: only {len(keys)} keys found; has the reader's layout changed?")
    entries = set()
    for line in (root / "tests/fuzz/scene.dict").read_text().splitlines():
        line = line.strip()
        if line.startswith('"') and line.endswith('"'):
            entries.add(line[1:-1].replace('\\"', '"'))
    missing = sorted(k for k in keys if k not in entries)
    missing += sorted(f'"{v}"' for v in values if f'"{v}"' not in entries)
    if missing:
        print("tests/fuzz/scene.dict lacks: " + ", ".join(missing))
        return 1
    print(f"scene.dict covers {len(keys)} keys and {len(values)} enumerated values")
    return 0


if __name__ == "__main__":
    sys.exit(main())
