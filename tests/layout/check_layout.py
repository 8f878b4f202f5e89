"""The layout's rules, checked on the source tree and the build:

- a process of the loop (services/<numsub|controller|plant|recorder|excite|instrument|openfresco>/)
  includes only common/, its own folder and the generated topic types: never
  another process's code nor the operator's command and offline procedures
  (services/marths/);
- services/marths/ may include the loop's pure models (to check a design on
  the controller's blocks, to fit a calibration on the emulator) but no node;
- a pure unit test links no DDS (ldd shows no libddsc);
- the controller's executable links no plant, calibration or design library
  (read from CMake's link closure, written by the build into
  controller_links.txt).

Usage: check_layout.py SOURCE_DIR BUILD_DIR UNIT_TEST [UNIT_TEST ...]"""
import os
import re
import subprocess
import sys

LOOP = ["numsub", "controller", "plant", "recorder", "excite", "instrument", "openfresco"]
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def includes(path):
    with open(path, encoding="utf-8") as f:
        return INCLUDE.findall(f.read())


def sources(folder):
    for root, _, files in os.walk(folder):
        for name in files:
            if name.endswith((".cpp", ".hpp", ".h")):
                yield os.path.join(root, name)


def main():
    src, build, tests = sys.argv[1], sys.argv[2], sys.argv[3:]
    problems = []
    for proc in LOOP:
        folder = os.path.join(src, "services", proc)
        for path in sources(folder):
            for inc in includes(path):
                if inc.startswith("services/") and not inc.startswith(f"services/{proc}/"):
                    problems.append(f"{os.path.relpath(path, src)} includes {inc}: a process of the loop includes "
                                    "only common/ and its own folder")
    for path in sources(os.path.join(src, "services", "marths")):
        for inc in includes(path):
            if inc.startswith("services/") and inc.endswith("_node.hpp"):
                problems.append(f"{os.path.relpath(path, src)} includes {inc}: the operator's side links no node")
    for t in tests:
        out = subprocess.run(["ldd", t], capture_output=True, text=True, check=True).stdout
        if "libddsc" in out:
            problems.append(f"{t}: a pure unit test links libddsc")
    links = os.path.join(build, "controller_links.txt")
    with open(links) as f:
        closure = f.read().split(";")
    for lib in ("marths_plant_model", "marths_plant_config", "marths_calibrate", "marths_design", "marths_sysid"):
        if lib in closure:
            problems.append(f"marths-controller links {lib} (link closure in {links})")
    for p in problems:
        print("layout:", p)
    print(f"layout: {len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
