#!/usr/bin/python3
"""Writes the numerical substructure of deploy/examples/multiaxial-3d.yaml:
data/structures/multiaxial_slab_M.mtx and multiaxial_slab_K.mtx.

The structure: a one-story 3D frame, a rigid floor block on four rubber
columns at the corners of a 0.5 x 0.4 m grid, the columns the same as the
LBCB's specimen (0.3 m long, diameter 0.1 m, 19.9026 N/mm laterally,
Poisson 0.49: services/plant/lbcb_plant.cpp's ColumnParams, base fixed, top
fixed to the floor). The column at corner A = (0, 0) is the physical one; the
model holds the floor and the other three. Its six DOF are the floor's rigid
motion at A (ux uy uz rx ry rz, A at the columns' top level), so the boundary
of the physical column is the model's every DOF: sway in x and y, torsion rz,
rocking rx and ry, and z at the corner from the rocking.

Mass: 800 kg, a 1.0 x 0.8 x 0.3 m block (uniform, so it overhangs the column
grid) whose centre is 0.1 m in x and 0.08 m in y off the grid's centre and
0.2 m above the columns' tops: the eccentricity makes it twist, the height
makes it rock. Rigid-body mass matrix about A, M = [m I, -m [c]x; m [c]x, I_A].
Stiffness: the sum over the three model columns of T_i^T K_col T_i, with
T_i carrying the floor's motion at A to the column's top (u_i = u_A + theta x d_i).

Why not structure.type frame3d: its nodes carry rotational inertia only from
the members' own mass (rho_A L^3/78), so the interface node's rotations have
modes near 100 Hz; with the box's 14 ms delay and the load cells' moment
noise those were unstable within 0.1 s in the loop, with and without
compensation (measured). A floor with its real rotational inertia is the
usual model of such a test.
Usage: make_multiaxial_model.py [--out data/structures]
"""
import argparse
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GRID = (0.5, 0.4)            # m, column lines in x and y
MASS = 800.0                 # kg
BLOCK = (1.0, 0.8, 0.3)      # m, the floor block
CENTRE = (GRID[0] / 2 + 0.10, GRID[1] / 2 + 0.08, 0.20)  # m, from A
COLUMN = dict(lateral=19902.6, length=0.3, diameter=0.1, poisson=0.49)


def column_stiffness(lateral, length, diameter, poisson):
    """6x6 at the top of a cantilever along +z (as the plant's ColumnParams::stiffness)."""
    l = length
    ei = lateral * l ** 3 / 12.0
    i_sec = np.pi * diameter ** 4 / 64.0
    e = ei / i_sec
    g = e / (2.0 * (1.0 + poisson))
    area = np.pi * diameter ** 2 / 4.0
    k = np.zeros((6, 6))
    kl, kc, kr = 12 * ei / l ** 3, 6 * ei / l ** 2, 4 * ei / l
    k[0, 0] = kl
    k[0, 4] = k[4, 0] = -kc
    k[4, 4] = kr
    k[1, 1] = kl
    k[1, 3] = k[3, 1] = kc
    k[3, 3] = kr
    k[2, 2] = e * area / l
    k[5, 5] = g * 2 * i_sec / l
    return k


def skew(d):
    return np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0.0]])


def model():
    kc = column_stiffness(**COLUMN)
    K = np.zeros((6, 6))
    for corner in [(GRID[0], 0.0), (0.0, GRID[1]), (GRID[0], GRID[1])]:
        t = np.eye(6)
        t[:3, 3:] = -skew(np.array([corner[0], corner[1], 0.0]))
        K += t.T @ kc @ t
    c = np.array(CENTRE)
    a, b, h = BLOCK
    i_cm = MASS / 12.0 * np.diag([b * b + h * h, a * a + h * h, a * a + b * b])
    M = np.zeros((6, 6))
    M[:3, :3] = MASS * np.eye(3)
    M[:3, 3:] = -MASS * skew(c)
    M[3:, :3] = MASS * skew(c)
    M[3:, 3:] = i_cm + MASS * (c @ c * np.eye(3) - np.outer(c, c))
    return M, K


def write(path, a, what):
    rows = [(i, j, a[i, j]) for j in range(6) for i in range(j, 6) if a[i, j] != 0.0]
    with open(path, "w") as f:
        f.write("%%MatrixMarket matrix coordinate real symmetric\n")
        f.write(f"% {what}. Written by scripts/make_multiaxial_model.py.\n")
        f.write("% DOFs: ux uy uz rx ry rz of the floor at corner A (m, rad).\n")
        f.write(f"6 6 {len(rows)}\n")
        for i, j, v in rows:
            f.write(f"{i + 1} {j + 1} {v:.17g}\n")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(HERE, "../data/structures"))
    o = ap.parse_args()
    M, K = model()
    assert np.all(np.linalg.eigvalsh(M) > 0) and np.all(np.linalg.eigvalsh(K) > 0)
    write(os.path.join(o.out, "multiaxial_slab_M.mtx"), M, "Mass of the multi-axial floor about corner A (kg, kg m, kg m^2)")
    write(os.path.join(o.out, "multiaxial_slab_K.mtx"), K, "Stiffness of its three model columns at A (N/m, N, N m)")
    w = np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real) / (2 * np.pi)
    print("model frequencies (Hz):", np.round(np.sort(w), 3))
