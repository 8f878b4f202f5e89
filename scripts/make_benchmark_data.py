#!/usr/bin/python3
"""Writes data/rths_benchmark/ from the benchmark's files as distributed
(Matrix Market M, K, C of cases 1-4 and the three unscaled records):

  caseN_{M,K,C}.mtx        the reference structure, copied unchanged;
  caseN_{MN,KN,CN}.mtx     its numerical substructure, MN = M - ME and so on,
                           ME, KE, CE the specimen's m_e, k_e, c_e at (1,1);
  caseN_iota.txt           the ground influence that numsub needs so that the
                           numerical model is excited by -M iota a_g (the
                           whole floor mass: the lab floor does not shake the
                           specimen): iota_N = MN^-1 M 1;
  <record>.csv             the records with a header marths' reader takes
                           ("time (s),acc (m/s^2)"), values unchanged.

Usage: make_benchmark_data.py SOURCE_DIR OUT_DIR
"""
import math
import os
import shutil
import sys

import numpy as np
import scipy.io

M_E, K_E, ZETA_E = 29.13, 1190e3, 0.0097
C_E = 2 * ZETA_E * math.sqrt(K_E * M_E)
RECORDS = ["elcentro_unscaled", "kobe_unscaled", "morgan_hill_unscaled"]


def write_mtx(path, a, comment):
    """Coordinate form (numsub reads it), every non-zero entry, full precision."""
    nz = [(i, j, a[i, j]) for j in range(a.shape[1]) for i in range(a.shape[0]) if a[i, j] != 0.0]
    with open(path, "w") as f:
        f.write("%%MatrixMarket matrix coordinate real general\n")
        f.write(f"% {comment}\n")
        f.write(f"{a.shape[0]} {a.shape[1]} {len(nz)}\n")
        for i, j, v in nz:
            f.write(f"{i + 1} {j + 1} {v!r}\n")


def main(src, out):
    os.makedirs(out, exist_ok=True)
    for case in range(1, 5):
        mats = {}
        for m in "MKC":
            name = f"case{case}_{m}.mtx"
            shutil.copyfile(os.path.join(src, name), os.path.join(out, name))
            mats[m] = scipy.io.mmread(os.path.join(src, name))
            mats[m] = mats[m].toarray() if hasattr(mats[m], "toarray") else np.asarray(mats[m])
        specimen = {"M": M_E, "K": K_E, "C": C_E}
        for m in "MKC":
            a = mats[m].copy()
            a[0, 0] -= specimen[m]
            write_mtx(os.path.join(out, f"case{case}_{m}N.mtx"), a,
                      f"RTHS benchmark case {case}: numerical substructure {m}N = {m} - {m}E, {m}E(1,1) = "
                      f"{specimen[m]!r} (specimen m_e {M_E}, k_e {K_E}, c_e = 2 zeta_e sqrt(k_e m_e), "
                      f"zeta_e {ZETA_E}; SI)")
        mn = mats["M"].copy()
        mn[0, 0] -= M_E
        iota = np.linalg.solve(mn, mats["M"] @ np.ones(3))
        with open(os.path.join(out, f"case{case}_iota.txt"), "w") as f:
            f.write(" ".join(repr(v) for v in iota) + "\n")
    for r in RECORDS:
        with open(os.path.join(src, r + ".csv")) as f:
            lines = f.read().splitlines()
        assert lines[0] == "time_s,accel_m_s2", lines[0]
        with open(os.path.join(out, r + ".csv"), "w") as f:
            f.write("time (s),acc (m/s^2)\n")
            f.write("\n".join(lines[1:]) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(sys.argv[1], sys.argv[2])
