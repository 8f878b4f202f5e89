#!/usr/bin/python3
"""Bode plots of `marths sysid DIR`: the 36 entries of H(f), measured (H1)
against the fitted model and, where present, the emulator's linearised
response; and the multiple coherence of each output.

Writes DIR/bode_magnitude.png, DIR/bode_phase.png, DIR/coherence.png.
Magnitudes are shown normalised by the excitation rms (|H_ij| rms_j / rms_i),
so translations and rotations share one scale; the axis labels say so."""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(d):
    with open(os.path.join(d, "frf.json")) as f:
        j = json.load(f)
    f_hz = np.array(j["f_hz"])

    def cplx(key):
        if j.get(key) is None:
            return None
        return np.array(j[key]["re"], dtype=float) + 1j * np.array(j[key]["im"], dtype=float)

    return j, f_hz, cplx("measured"), cplx("fitted"), cplx("emulator_linearised"), np.array(j["coherence"], dtype=float)


def main(d):
    j, f, hm, hf, hl, coh = load(d)
    dof = j["dof"]
    rms = np.array(j["excitation_rms"])
    scale = rms[None, :] / rms[:, None]
    lo, hi = j["band_hz"]
    # Above the excited band H1 has no input power to divide by: the measured
    # points are not shown there, the models are (to 1.4 x the band).
    shown = f <= 1.4 * hi
    excited = f <= hi
    curves = [("measured (H1)", hm, dict(color="0.2", lw=0, marker=".", ms=3)),
              ("fitted model", hf, dict(color="tab:red", lw=1.3))]
    if hl is not None:
        curves.append(("emulator linearised", hl, dict(color="tab:blue", lw=1.0, ls="--")))

    for kind in ("magnitude", "phase"):
        fig, axes = plt.subplots(6, 6, figsize=(19, 15), sharex=True)
        for i in range(6):
            for k in range(6):
                ax = axes[i, k]
                # Phases on one branch: the fitted curve unwrapped, the others
                # within 180 deg of it (a noisy off-diagonal would otherwise
                # unwrap into whole turns).
                ref = np.unwrap(np.angle(hf[shown, i, k]))
                for label, h, style in curves:
                    sel = excited if h is hm else shown
                    if kind == "magnitude":
                        ax.semilogy(f[sel], np.abs(h[sel, i, k]) * scale[i, k], label=label, **style)
                    else:
                        r = ref[: sel.sum()]
                        ph = r + np.angle(np.exp(1j * (np.angle(h[sel, i, k]) - r)))
                        ax.plot(f[sel], np.degrees(ph), label=label, **style)
                ax.axvspan(lo, hi, color="0.93", zorder=-1)
                ax.grid(True, lw=0.3)
                if i == 0:
                    ax.set_title(f"input {dof[k]}", fontsize=10)
                if k == 0:
                    ax.set_ylabel(f"output {dof[i]}\n" + ("|H| rms_j/rms_i" if kind == "magnitude" else "phase, deg"),
                              fontsize=9)
                if i == 5:
                    ax.set_xlabel("f, Hz")
                ax.tick_params(labelsize=7)
        axes[0, 0].legend(fontsize=7, loc="lower left")
        fig.suptitle(f"marths sysid: H(f) {kind}, x_cmd -> x_meas (grey band: fitted {lo:g}-{hi:g} Hz; "
                     f"{j['averages']} averages)", fontsize=13)
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        fig.savefig(os.path.join(d, f"bode_{kind}.png"), dpi=70)
        plt.close(fig)

    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True, sharey=True)
    for i in range(6):
        ax = axes.flat[i]
        ax.plot(f[shown], coh[shown, i], color="tab:green")
        ax.axhline(0.9, color="0.5", lw=0.8, ls=":")
        ax.axvspan(lo, hi, color="0.93", zorder=-1)
        ax.set_title(f"output {dof[i]}")
        ax.set_ylim(0, 1.02)
        ax.grid(True, lw=0.3)
    for ax in axes[1]:
        ax.set_xlabel("f, Hz")
    fig.suptitle("multiple coherence of each output")
    fig.tight_layout()
    fig.savefig(os.path.join(d, "coherence.png"), dpi=80)
    plt.close(fig)
    print(f"sysid_plots: {d}/bode_magnitude.png, bode_phase.png, coherence.png")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: sysid_plots.py DIR (a marths sysid --out folder)")
    main(sys.argv[1])
