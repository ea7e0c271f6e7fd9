#!/usr/bin/env python3
"""The lattice stiffness of a central repulsion (tests/validation/HISTORY.md, Still water: the eighteenth landing).

A particle i pushed by its neighbors j along r_hat_ij with a magnitude c f(r_ij), c = p_i - p_hat_i held fixed
(the repulsion of Eq. 5 at rest), has on the square or cubic lattice of spacing 1 the stiffness matrix

    D(k) = sum_j (1 - cos k.r_j) ( -f'(r_j) r_hat r_hat^T - f(r_j) / r_j (I - r_hat r_hat^T) )

over the neighbors within re: a lattice mode of wave vector k and polarization e grows where e^T D(k) e < 0.
f = w r^-m with the log weight w = ln(re / r); m = 1 is Eq. 5's term (w r_ij / r^2), m = 0 is w r_hat (the
experiment of the eighteenth landing). Prints the smallest eigenvalue of D over a grid of k in [0, pi]^dim.

    /usr/bin/python3 tests/validation/repulsion_stiffness.py
"""
import itertools

import numpy as np


def stiffness(k, re, dim, m):
    reach = int(np.ceil(re))
    d = np.zeros((dim, dim))
    for v in itertools.product(range(-reach, reach + 1), repeat=dim):
        v = np.array(v, float)
        r = np.linalg.norm(v)
        if r == 0.0 or r >= re:
            continue
        w, dw = np.log(re / r), -1.0 / r
        f = w * r ** -m
        df = dw * r ** -m - m * w * r ** (-m - 1)
        n = np.outer(v / r, v / r)
        d += (1.0 - np.cos(k @ v)) * (-df * n - (f / r) * (np.eye(dim) - n))
    return d


def smallest(re, dim, m, points=13):
    best, where = np.inf, None
    for k in itertools.product(np.linspace(0.0, np.pi, points), repeat=dim):
        k = np.array(k)
        if not k.any():
            continue
        e = np.linalg.eigvalsh(stiffness(k, re, dim, m)).min()
        if e < best:
            best, where = e, k / np.pi
    return best, where


def main():
    for dim in (2, 3):
        for re in (2.0, 2.1, 2.5, 3.1):
            cells = []
            for m in (1, 0):
                e, k = smallest(re, dim, m)
                cells.append(f"f = w r^-{m}: {e:+.3f} at k/pi = {np.round(k, 2)}")
            print(f"{dim}D, re = {re} l0: " + "; ".join(cells))


if __name__ == "__main__":
    main()
