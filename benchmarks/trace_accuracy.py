"""Accuracy of Gamma and nu from accelerometer traces, on synthetic traces.

Every trace is `acquisition.synthetic_trace` with its defaults (10 kHz, 50 ms
pre-trigger, 0.05 g offset, recoil lobe 30% of Gamma over two pulse
durations, ringing 10% at 350 Hz decaying in 10 ms, mains hum 2% of Gamma at
50 or 60 Hz alternately) and white noise of sd ``noise * Gamma``. Printed per
noise level and pulse frequency, over Gamma in {2, 5, 10, 20, 30} and the
seeds: the bias, the rms and the 95th percentile of the relative errors, and
the share of taps within 1% (the goal at 2% noise: Gamma and nu within 1%).

Run: ``python benchmarks/trace_accuracy.py [--seeds N]``.
"""

import argparse
import time

import numpy as np

from acquisition import analyze_trace, synthetic_trace

NOISES = (0.005, 0.01, 0.02, 0.05, 0.1)
NUS_HZ = (20.0, 30.0, 60.0, 100.0)
GAMMAS = (2.0, 5.0, 10.0, 20.0, 30.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=40, help="traces per (noise, nu, Gamma)")
    args = parser.parse_args()
    print(f"{'noise':>6} {'nu_Hz':>6} | {'Gamma: bias%':>12} {'rms%':>6} {'p95%':>6} "
          f"{'<1%':>5} | {'nu: bias%':>9} {'rms%':>6} {'p95%':>6} {'<1%':>5} | failed")
    start, fits = time.perf_counter(), 0
    for noise in NOISES:
        for nu in NUS_HZ:
            eg, en, failed = [], [], 0
            for gamma in GAMMAS:
                for seed in range(args.seeds):
                    t, a = synthetic_trace(gamma, nu, seed, noise=noise,
                                           hum_hz=50.0 if seed % 2 else 60.0)
                    p = analyze_trace(t, a)
                    fits += 1
                    if p.status != "ok":
                        failed += 1
                        continue
                    eg.append(100 * (p.gamma / gamma - 1))
                    en.append(100 * (p.nu / nu - 1))
            eg, en = np.array(eg), np.array(en)
            row = [f"{noise:6.3f} {nu:6.0f} |"]
            for e in (eg, en):
                row.append(f"{e.mean():+12.3f} {np.sqrt(np.mean(e ** 2)):6.3f} "
                           f"{np.percentile(abs(e), 95):6.3f} {np.mean(abs(e) < 1):5.0%} |")
            row.append(f" {failed}")
            print(" ".join(row))
    elapsed = time.perf_counter() - start
    print(f"{fits} traces in {elapsed:.1f} s ({1e3 * elapsed / fits:.1f} ms per trace, "
          "generation included)")


if __name__ == "__main__":
    main()
