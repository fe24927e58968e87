#!/usr/bin/env python3
"""Steps the built-in rope and hanging cloth from Python and plots their energies.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/energies.py [--frames N] [--out DIR]

Each scene is loaded, edited as data (here: a stiffer cloth), built and stepped in a Python loop
through the same step pipeline as `taut run`; after each step the diagnostics give the kinetic,
gravitational + elastic potential and total energy. The plot, DIR/energies.png, is drawn with
matplotlib's Agg backend (no display needed). The total is not conserved: the implicit-Euler
step damps it, and the few XPBD iterations of these scenes leave their stiff constraints partly
unsatisfied, which the elastic energy (1/2 C^2 / compliance) shows as peaks when the body swings
through its lowest point (docs/solvers.md measures this against Newton).
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import taut  # noqa: E402


def energies(scene, frames):
    """Steps `scene` for `frames` frames; returns times and (kinetic, potential, elastic) per frame."""
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    rows = []
    report = None
    for f in range(frames + 1):
        if f > 0:
            report = solver.step(model, state)  # releases the GIL; state changes in place
        d = taut.diagnostics(model, state, report)
        rows.append((state.time, d["kinetic_energy"], d["potential_energy"], d["elastic_energy"]))
    lowest = state.position[:, 1].min()  # state.position is an (n, 3) view, no copy
    return np.array(rows), lowest


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--out", default="out/python")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)

    rope = taut.load_scene("rope")
    cloth = taut.load_scene("hanging_cloth")
    cloth.data["objects"][0]["material"]["young"] = 5e6  # the scene is plain data: edit, then build

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for ax, (label, scene) in zip(axes, [("rope", rope), ("cloth", cloth)]):
        e, lowest = energies(scene, args.frames)
        t, kinetic, potential, elastic = e.T
        total = kinetic + potential
        ax.plot(t, kinetic, label="kinetic")
        ax.plot(t, potential, label="potential (gravity + elastic)")
        ax.plot(t, elastic, label="elastic")
        ax.plot(t, total, "k--", label="total")
        ax.set_title("%s (%s)" % (label, scene.solver["name"]))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("energy (J)")
        ax.legend(fontsize=8)
        print("%s: %d frames, total energy %.6g J -> %.6g J, lowest point y = %.4f m" %
              (label, args.frames, total[0], total[-1], lowest))
    fig.tight_layout()
    path = os.path.join(args.out, "energies.png")
    fig.savefig(path, dpi=100)
    print("plot: %s" % path)


if __name__ == "__main__":
    main()
