# SPDX-License-Identifier: Apache-2.0
"""Render the MaterialStrokeSolve check scene with Blender Cycles (an independent renderer).

A diffuse ground plane and a diffuse horizontal cylinder lying on it, lit by a Sun
lamp of known strength and colour and a uniform world of known colour, seen by a
pinhole camera at the origin looking down -Z (DropletFX world frame, +Y up),
pitched by --pitch degrees (camera.h convention).
In Cycles a sun of strength S on albedo rho gives radiance rho*S*cos(theta)/pi and
a uniform world of radiance L gives rho*L on an unoccluded surface, so the solve
should recover E_sun = S*colour and L_env = world colour (docs/design.md §1 units).

By default only direct light is rendered (--bounces 0): the ground is black to the
cylinder below its horizon (the solve's Cmodel=skydome), and there is no interreflection.
With --bounces N (N diffuse bounces, as in any photo) the plane and the cylinder light
each other and hide part of each other's sky (the solve's Cmodel=visibility with
interreflection). --sky PANORAMA.exr replaces the uniform world by a lat-long panorama
(Environment Texture, equirectangular; zenith on the top row in both conventions, so an
azimuth-independent sky reads the same in DropletFX and Cycles). --passes writes a
multilayer EXR with the Normal and Position passes beside Combined (a user's proxy:
plugins/proxy/README.md, "Your own proxy").

Usage (headless):
  blender -b --factory-startup -noaudio --python-exit-code 1 \
      --python scripts/blender/strokesolve_scene.py -- --out render.exr [options]
The DropletFX world (x, y, z) is Blender's (x, -z, y): a proper rotation (Blender is
+Z up). Pixel (0,0) of the EXR is the top-left corner, as in camera.h.
"""
import argparse
import math
import os
import sys

import bpy
from mathutils import Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dfx_cycles import reference_scene  # noqa: E402


def triple(text):
    values = [float(v) for v in text.split(",")]
    if len(values) != 3:
        raise argparse.ArgumentTypeError("need x,y,z")
    return values


def to_blender(v):
    x, y, z = v
    return Vector((x, -z, y))


def parse():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", required=True)
    p.add_argument("--width", type=int, default=96)
    p.add_argument("--height", type=int, default=72)
    p.add_argument("--hfov", type=float, default=40.0, help="horizontal field of view, degrees")
    p.add_argument("--pitch", type=float, default=0.0, help="camera pitch, degrees (positive looks up)")
    p.add_argument("--samples", type=int, default=64)
    p.add_argument("--sun", type=triple, default=[0.4, 0.8, 0.45], help="towards the sun (dfx world)")
    p.add_argument("--sun-strength", type=float, default=3.0)
    p.add_argument("--sun-colour", type=triple, default=[1.0, 0.9, 0.75])
    p.add_argument("--world", type=triple, default=[0.18, 0.24, 0.34])
    p.add_argument("--plane-y", type=float, default=-1.0)
    p.add_argument("--plane-size", type=float, nargs=2, default=[400.0, 400.0],
                   metavar=("X", "Z"), help="extent of the ground in dfx x and z (default: the horizon)")
    p.add_argument("--plane-centre-z", type=float, default=0.0)
    p.add_argument("--plane-albedo", type=triple, default=[0.5, 0.5, 0.5])
    p.add_argument("--cyl-albedo", type=triple, default=[0.6, 0.35, 0.2])
    p.add_argument("--cyl-centre", type=triple, default=[0.0, -0.6, -5.0])
    p.add_argument("--cyl-radius", type=float, default=0.4)
    p.add_argument("--cyl-half-length", type=float, default=1.6)
    p.add_argument("--cyl-vertical", action="store_true",
                   help="stand the cylinder on its end (axis along dfx +Y) instead of along dfx X")
    p.add_argument("--bounces", type=int, default=0, help="diffuse bounces (0: direct light only)")
    p.add_argument("--sky", default="", help="lat-long panorama EXR for the world (else uniform)")
    p.add_argument("--passes", action="store_true", help="multilayer EXR with Normal, Position")
    return p.parse_args(argv)


def diffuse_material(name, albedo):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (albedo[0], albedo[1], albedo[2], 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0  # Lambertian
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def main():
    a = parse()
    # Direct light only (bounces 0), or that many diffuse bounces.
    scene = reference_scene(a.width, a.height, a.samples, max_bounces=a.bounces,
                            diffuse_bounces=a.bounces)

    # World: uniform radiance, or a panorama.
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (a.world[0], a.world[1], a.world[2], 1.0)
    bg.inputs["Strength"].default_value = 1.0
    if a.sky:
        env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
        env.image = bpy.data.images.load(a.sky)
        env.image.colorspace_settings.name = "Non-Color"
        env.interpolation = "Linear"
        env.projection = "EQUIRECTANGULAR"
        world.node_tree.links.new(env.outputs["Color"], bg.inputs["Color"])
    scene.world = world

    # Camera at the origin looking down dfx -Z (Blender +Y), dfx +Y up (Blender +Z).
    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.angle = math.radians(a.hfov)
    cam_data.clip_start = 0.01
    cam_data.clip_end = 1000.0
    cam = bpy.data.objects.new("camera", cam_data)
    cam.location = (0.0, 0.0, 0.0)
    cam.rotation_euler = (math.radians(90.0 + a.pitch), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam

    # Sun lamp: emits along its local -Z, so -Z must point away from the sun.
    sun_data = bpy.data.lights.new("sun", type="SUN")
    sun_data.energy = a.sun_strength
    sun_data.color = a.sun_colour
    sun_data.angle = 0.0
    sun = bpy.data.objects.new("sun", sun_data)
    towards_sun = to_blender(a.sun).normalized()
    sun.rotation_euler = (-towards_sun).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(sun)

    # Ground plane y = plane_y (dfx), i.e. Blender z = plane_y; by default large so it is
    # the horizon, else a table of plane_size (dfx x, z) centred at dfx z = plane_centre_z.
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, -a.plane_centre_z, a.plane_y))
    plane = bpy.context.active_object
    plane.scale = (a.plane_size[0], a.plane_size[1], 1.0)
    plane.data.materials.append(diffuse_material("plane", a.plane_albedo))

    # Cylinder along dfx X (Blender X): Blender's primitive is along its local Z.
    c = to_blender(a.cyl_centre)
    # Standing (--cyl-vertical): Blender's own axis, Blender Z = dfx Y.
    rotation = (0.0, 0.0, 0.0) if a.cyl_vertical else (0.0, math.radians(90.0), 0.0)
    bpy.ops.mesh.primitive_cylinder_add(vertices=256, radius=a.cyl_radius,
                                        depth=2.0 * a.cyl_half_length, location=c,
                                        rotation=rotation)
    cyl = bpy.context.active_object
    # Smooth sides, sharp caps: without auto-smooth the rim normals average with the
    # caps' and tilt the side's shading along the whole length.
    bpy.ops.object.shade_smooth()
    cyl.data.use_auto_smooth = True
    cyl.data.auto_smooth_angle = math.radians(30.0)
    cyl.data.materials.append(diffuse_material("cylinder", a.cyl_albedo))

    if a.passes:
        layer = scene.view_layers[0]
        layer.use_pass_normal = True
        layer.use_pass_position = True
        scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.filepath = a.out
    bpy.ops.render.render(write_still=True)


main()
