#!/usr/bin/env python3
"""Renders the Mitsuba 3 reference of a radcast TOML scene.

    python3 tools/mitsuba/render.py SCENE.toml -o REF.exr [--spp N] [--width W --height H]
        [--variant scalar_rgb|llvm_ad_rgb] [--pass-spp P] [--seed S]

Converts the scene with to_mitsuba.py into target/mitsuba/<scene>/ (or --work DIR), renders
it with Mitsuba's `path` integrator (unbounded depth, box pixel filter, independent sampler)
and writes a float32 RGB EXR that `radcast compare` and `radcast bench-error --ref` read.
High sample counts are rendered in passes of --pass-spp samples with different seeds and
averaged (equal weights, so the mean is exactly the N-sample estimate), which keeps the
llvm variant's wavefront memory bounded and lets a long run print its progress.

Mitsuba uses every core; run it under `nice -n 19`. Both drjit.set_thread_count(1) and
`taskset -c 0` made the scalar variant hang here (Mitsuba 3.9.1).

Needs `pip install mitsuba` (and numpy). `scalar_rgb` needs nothing else; `llvm_ad_rgb` is
faster and needs libLLVM (Debian: libllvm19; DRJIT_LIBLLVM_PATH points Dr.Jit at it).
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import to_mitsuba  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--pass-spp", type=int, default=64)
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", help="directory for the converted scene")
    ap.add_argument("--mixed", choices=["blend", "plugin"],
                    help="materials with several lobes: Mitsuba's blendbsdf, or radcast_bsdf.py's "
                    "exact model (default: plugin on llvm variants, blend on scalar ones, where a "
                    "Python BSDF is called per sample)")
    a = ap.parse_args()

    import mitsuba as mi
    import numpy as np

    mi.set_variant(a.variant)
    mixed = a.mixed or ("plugin" if a.variant.startswith("llvm") else "blend")
    if mixed == "plugin":
        import radcast_bsdf

        radcast_bsdf.register()
    name = os.path.splitext(os.path.basename(a.scene))[0]
    work = a.work or os.path.join("target", "mitsuba", name)
    pass_spp = min(a.pass_spp, a.spp)
    try:
        xml = to_mitsuba.convert(a.scene, work, a.width, a.height, pass_spp, mixed)
    except to_mitsuba.Unsupported as e:
        sys.exit(f"render: {a.scene}: not converted: {e}")
    scene = mi.load_file(xml)
    passes = (a.spp + pass_spp - 1) // pass_spp
    if passes * pass_spp != a.spp:
        sys.exit(f"render: --spp {a.spp} is not a multiple of --pass-spp {pass_spp}")
    acc = None
    t0 = time.time()
    for k in range(passes):
        img = np.array(mi.render(scene, spp=pass_spp, seed=a.seed * 1_000_003 + k), dtype=np.float64)
        acc = img if acc is None else acc + img
        if passes > 1:
            print(f"pass {k + 1}/{passes}: {time.time() - t0:.1f} s", flush=True)
    mean = (acc / passes).astype(np.float32)
    if not np.all(np.isfinite(mean)):
        sys.exit("render: non-finite pixels")
    mi.Bitmap(mean, mi.Bitmap.PixelFormat.RGB).write(a.output)
    print(f"mitsuba {a.variant} (mixed: {mixed}): {mean.shape[1]}x{mean.shape[0]} {a.spp} spp in {time.time() - t0:.1f} s -> {a.output}")


if __name__ == "__main__":
    main()
