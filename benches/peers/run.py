#!/usr/bin/env python3
"""tumble and LAMMPS side by side on the same problem: the paper's alpha = 0 model, N = 1024
bidisperse disks at phi = 0.84, gammadot = 1e-4, dt = 0.02, one core, after a warm-up.

    benches/peers/run.py            # warm-up strain 1, measured strain 2 (a few minutes)
    benches/peers/run.py --quick    # warm-up strain 0.1, measured strain 0.2 (a check)

Installs LAMMPS (PyPI `lammps` and `mpich`) into benches/peers/.venv if it is missing, runs
LAMMPS (benches/peers/disks.lmp), then `tumble run` (target/release/tumble, built if
missing), and prints both codes' steady-state throughput in particle-steps per second, their
ratio, and both codes' mean pressure and shear stress with block-average errors (10 blocks
over the measured run, the estimator of tumble's summary.json).

Both start from random, overlapping positions (each its own generator) and are compared after
the warm-up. tumble's throughput is that of the measured steps alone: it runs the warm-up once
more on its own and the difference of the wall times is what is divided. LAMMPS reports its
measured run's own figure. LAMMPS steps with Euler (one force evaluation per step), tumble
with Heun (two): the ratio is per step, as a user sees it.
"""

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
VENV = HERE / ".venv"
LAMMPS = "lammps==2025.7.22.4.0"

N, PHI, RATE, DT, RATIO = 1024, 0.84, 1e-4, 0.02, 1.4
BLOCKS = 10


def box_side():
    """Side of the square box of N bidisperse disks (half D = 1, half D = 1.4) at PHI."""
    area = N // 2 * math.pi / 4 * (1 + RATIO**2)
    return math.sqrt(area / PHI)


def lmp_binary():
    lmp = VENV / "bin" / "lmp"
    if not lmp.exists():
        print(f"installing {LAMMPS} and mpich into {VENV} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        pip = [str(VENV / "bin" / "python"), "-m", "pip", "install", "--quiet"]
        subprocess.run(pip + [LAMMPS, "mpich"], check=True)
    return lmp


def tumble_binary():
    binary = Path(os.environ.get("TUMBLE", ROOT / "target" / "release" / "tumble"))
    if not binary.exists():
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return binary


def block_average(samples):
    """Mean and the standard error of the mean of BLOCKS block means (tumble's estimator)."""
    n = len(samples)
    mean = sum(samples) / n
    size = n // BLOCKS
    skip = n - size * BLOCKS
    means = [sum(samples[skip + b * size : skip + (b + 1) * size]) / size for b in range(BLOCKS)]
    m = sum(means) / BLOCKS
    var = sum((x - m) ** 2 for x in means) / (BLOCKS - 1)
    return mean, math.sqrt(var / BLOCKS)


def run_lammps(work, warm, steps, every):
    log = work / "log.lammps"
    args = [str(lmp_binary()), "-in", str(HERE / "disks.lmp"), "-log", str(log), "-screen", "none"]
    for k, v in dict(L=repr(box_side()), seed=4242, dt=DT, rate=RATE, warm=warm, steps=steps, every=every).items():
        args += ["-var", k, str(v)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run(args, cwd=work, env=env, check=True)
    text = log.read_text()
    measured = text.split("MEASURED RUN", 1)[1]
    rate = float(re.search(r"([\d.]+) Matom-step/s", measured).group(1)) * 1e6
    rows = re.findall(r"^\s*(\d+)\s+(\S+)\s+(\S+)\s*$", measured, re.M)
    # The thermo line at the start of the measured run repeats the warm-up's last one.
    samples = [(float(p), float(s)) for step, p, s in rows if int(step) > warm]
    return rate, samples


def scene(name, warm, total, every):
    # The warm-up run alone is only timed: discard half of it so that the scene is valid.
    discard = warm if total > warm else warm // 2
    return f"""(
    name: "{name}",
    seed: 4242,
    particles: Bidisperse(shape: Spherocylinder(alpha: 0.0), count: {N}, phi: {PHI}, size_ratio: {RATIO}),
    box: LeesEdwards(strain_rate: {RATE}),
    dynamics: [CellList(skin: 0.3), SpineContacts, HarmonicRepulsion(k_e: 1.0), MeanFieldDrag(k_d: 1.0), Heun(dt: {DT})],
    observers: [Stress, Energy],
    run: (duration: Steps({total}), sample_every: Steps({every}), discard: Steps({discard}), blocks: {BLOCKS}),
)
"""


def run_tumble(work, warm, steps, every):
    def one(total):
        path = work / f"tumble-{total}.ron"
        path.write_text(scene(f"peers-{total}", warm, total, every))
        out = work / f"out-{total}"
        cmd = [str(tumble_binary()), "run", str(path), "--threads", "1", "--quiet", "--output", str(out)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return json.loads((out / "summary.json").read_text())

    short, full = one(warm), one(warm + steps)
    wall = full["performance"]["wall_seconds"] - short["performance"]["wall_seconds"]
    estimates = full["steady_state"]["estimates"]
    return N * steps / wall, estimates


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="warm-up strain 0.1, measured strain 0.2")
    parser.add_argument("--warm", type=float, default=1.0, help="warm-up strain (default 1)")
    parser.add_argument("--measure", type=float, default=2.0, help="measured strain (default 2)")
    opts = parser.parse_args()
    warm_strain, measure_strain = (0.1, 0.2) if opts.quick else (opts.warm, opts.measure)
    per_strain = round(1 / (RATE * DT))
    warm, steps = round(warm_strain * per_strain), round(measure_strain * per_strain)
    every = max(1, steps // 2000)
    print(f"N = {N} disks, phi = {PHI}, gammadot = {RATE}, dt = {DT}, box side {box_side():.6f}")
    print(f"warm-up {warm} steps (strain {warm_strain}), measured {steps} steps (strain {measure_strain}), "
          f"a sample every {every} steps, {BLOCKS} blocks")
    work = Path(tempfile.mkdtemp(prefix="tumble-peers-"))
    try:
        lmp_rate, lmp_samples = run_lammps(work, warm, steps, every)
        tum_rate, est = run_tumble(work, warm, steps, every)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    lp = block_average([p for p, _ in lmp_samples])
    ls = block_average([s for _, s in lmp_samples])
    tp = (est["pressure"]["mean"], est["pressure"]["error"])
    ts = (est["shear_stress"]["mean"], est["shear_stress"]["error"])
    print()
    print(f"{'':10} {'particle-steps/s':>17} {'pressure':>24} {'shear stress':>24}")
    print(f"{'LAMMPS':10} {lmp_rate:17.3e} {lp[0]:12.6f} +- {lp[1]:9.6f} {ls[0]:12.6f} +- {ls[1]:9.6f}  (Euler)")
    print(f"{'tumble':10} {tum_rate:17.3e} {tp[0]:12.6f} +- {tp[1]:9.6f} {ts[0]:12.6f} +- {ts[1]:9.6f}  (Heun)")
    print()
    print(f"tumble / LAMMPS throughput: {tum_rate / lmp_rate:.3f}")
    for what, a, b in [("pressure", tp, lp), ("shear stress", ts, ls)]:
        sigma = math.hypot(a[1], b[1])
        print(f"{what}: difference {a[0] - b[0]:+.6f} = {(a[0] - b[0]) / sigma:+.2f} combined errors")


if __name__ == "__main__":
    main()
