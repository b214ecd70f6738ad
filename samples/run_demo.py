#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
"""The README's main job from Python: samples/run_demo.sh, operator for operator.

    PYTHONPATH=build/python python3 samples/run_demo.py [--out DIR] [--threads N]

writes DIR/final.exr and DIR/final.png (default DIR: out/), the same files
bit for bit as `bash samples/run_demo.sh` (python/tests/test_demo.py checks it).
Each step is the dfxtool command of samples/run_demo.sh written beside it.
"""

import argparse
import os
import sys

import dropletfx as dfx


def main(argv=None):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(root, "out"), help="output folder")
    parser.add_argument("--threads", type=int, default=0, help="threads (0 = all cores)")
    args = parser.parse_args(argv)
    s = os.path.join(root, "samples")
    n = args.threads
    os.makedirs(args.out, exist_ok=True)

    lb = os.path.join(s, "ladybird")
    # samples/ladybird/ladybird.jpg --label photo
    photo = dfx.read(os.path.join(lb, "ladybird.jpg"))
    # $(cat samples/ladybird/ladybird_proxy.txt) --label stem
    with open(os.path.join(lb, "ladybird_proxy.txt")) as f:
        verb, modifiers = dfx.parse_command(f.read().strip())
    stem = dfx.op(verb, [photo], nthreads=n, params=modifiers)
    # photo stem --dofestimate --label stemlens
    stemlens = dfx.dofestimate(photo, stem, nthreads=n)
    # photo $(cat ladybird_blade_proxy.txt) ladybird_blade_mask.png --proxymask --label blade
    with open(os.path.join(lb, "ladybird_blade_proxy.txt")) as f:
        verb, modifiers = dfx.parse_command(f.read().strip())
    plane = dfx.op(verb, [photo], nthreads=n, params=modifiers)
    blade = dfx.proxymask(plane, os.path.join(lb, "ladybird_blade_mask.png"), nthreads=n)
    # stemlens blade --proxymerge --label proxy
    proxy = dfx.proxymerge(stemlens, blade, nthreads=n)
    # photo proxy ladybird_materials.png --strokesolve:$(cat ladybird_sun.txt):max_iterations=400
    #   --label solve
    with open(os.path.join(lb, "ladybird_sun.txt")) as f:
        _, sun = dfx.parse_command("--strokesolve:" + f.read().strip() + ":max_iterations=400")
    solve = dfx.op("strokesolve", [photo, proxy, os.path.join(lb, "ladybird_materials.png")],
                   nthreads=n, params=sun)
    # photo proxy --photoenv --label surroundings
    surroundings = dfx.photoenv(photo, proxy, nthreads=n)
    # proxy solve surroundings --shrescale:mu=luminance --label env
    env = dfx.shrescale(proxy, solve, surroundings, mu="luminance", nthreads=n)
    # proxy ladybird_droplets.png --heightfield --resting
    heights = dfx.heightfield(os.path.join(lb, "ladybird_droplets.png"), nthreads=n)
    drops = dfx.resting(proxy, heights, nthreads=n)
    # proxy --hanging:max_tilt=30 ladybird_hanging.json  (appends to the resting droplets
    # below it; max_tilt=30: the stem's underside, not its face, samples/ladybird/README.md)
    drops = dfx.hanging(proxy, meshes=drops, placements=os.path.join(lb, "ladybird_hanging.json"),
                        max_tilt=30, nthreads=n)
    # --smooth:level=2 --label drops
    drops = dfx.smooth(drops, level=2, nthreads=n)
    # photo proxy solve env drops --dropletrender --label coverage --diffcomp
    render = dfx.dropletrender(photo, proxy, solve, env, drops, nthreads=n)
    composite = dfx.diffcomp(render.I, render.I_aug, render.I_naug, render.M, nthreads=n)
    # photo --swap coverage --grain
    final = dfx.grain(photo, composite, render.M, nthreads=n)
    # -o out/final.exr -o out/final.png
    final.write(os.path.join(args.out, "final.exr"))
    final.write(os.path.join(args.out, "final.png"))
    print("demo: wrote %s and %s" % (os.path.join(args.out, "final.exr"),
                                     os.path.join(args.out, "final.png")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
