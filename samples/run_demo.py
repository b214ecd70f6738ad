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

    # samples/photo/leaf.jpg --label photo
    photo = dfx.read(os.path.join(s, "photo", "leaf.jpg"))
    # $(cat samples/photo/leaf_proxy.txt) --label proxy
    with open(os.path.join(s, "photo", "leaf_proxy.txt")) as f:
        verb, modifiers = dfx.parse_command(f.read().strip())
    proxy = dfx.op(verb, [photo], nthreads=n, params=modifiers)
    # photo proxy leaf_materials.png --strokesolve --label solve
    solve = dfx.strokesolve(photo, proxy, os.path.join(s, "photo", "leaf_materials.png"),
                            nthreads=n)
    # proxy solve sunset.exr --shrescale --label env
    env = dfx.shrescale(proxy, solve, os.path.join(s, "panoramas", "sunset.exr"), nthreads=n)
    # proxy leaf_droplets.png --heightfield --resting
    heights = dfx.heightfield(os.path.join(s, "photo", "leaf_droplets.png"), nthreads=n)
    drops = dfx.resting(proxy, heights, nthreads=n)
    # proxy --hanging leaf_hanging.json  (appends to the resting droplets below it)
    drops = dfx.hanging(proxy, meshes=drops,
                        placements=os.path.join(s, "photo", "leaf_hanging.json"), nthreads=n)
    # --smooth:level=2 --label drops
    drops = dfx.smooth(drops, level=2, nthreads=n)
    # photo proxy solve env drops --dropletrender --diffcomp
    render = dfx.dropletrender(photo, proxy, solve, env, drops, nthreads=n)
    final = dfx.diffcomp(render.I, render.I_aug, render.I_naug, render.M, nthreads=n)
    # -o out/final.exr -o out/final.png
    final.write(os.path.join(args.out, "final.exr"))
    final.write(os.path.join(args.out, "final.png"))
    print("demo: wrote %s and %s" % (os.path.join(args.out, "final.exr"),
                                     os.path.join(args.out, "final.png")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
