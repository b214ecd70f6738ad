# SPDX-License-Identifier: Apache-2.0
"""Cycles reference for GlassTemplate's pane renderer (tests/glasstemplate/cycles_test.cpp).

  blender -b --factory-startup -noaudio --python-exit-code 1 --python cycles_pane_scene.py -- \
      --out OUT.exr --background BG.exr --res 80x60 --hfov 40 --glass 0.5 --behind 1.0 \
      --cap-centre 50,26 --cap-radius 18 --cap-height 7 --room 0.02 --spp 128

The scene in GlassTemplate's camera space, used as Blender's world frame (both: camera at
the origin looking down -Z, +Y up): a spherical-cap water droplet (Glass BSDF, sharp, IOR
1.333, closed by a flat base on the glass plane z = -glass) whose contact circle is centred
over pixel --cap-centre; cap radius/height are in pixels of the glass (one pixel =
glass/f metres, f = (W/2)/tan(hfov/2)); a background plane at z = -(glass + behind) with an
emission texture (--background, linear, bilinear, clamped) sized so that it exactly fills
the frame; a uniform world of radiance --room. No glass pane object: its faces are parallel
and GlassTemplate treats it as ideal. Film: box filter 1 px, no denoising, linear EXR.
"""
import math
import os
import sys

import bmesh
import bpy
from mathutils import Vector

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts",
                                "blender"))
from dfx_cycles import reference_scene, script_options, water_material  # noqa: E402


def options():
    return script_options({"out": "/tmp/pane.exr", "background": "", "res": "80x60", "hfov": "40",
                           "glass": "0.5", "behind": "1.0", "cap-centre": "50,26",
                           "cap-radius": "18", "cap-height": "7", "room": "0.02", "spp": "128",
                           "threads": "2", "ior": "1.333"})


def main():
    o = options()
    width, height = (int(v) for v in o["res"].split("x"))
    hfov = math.radians(float(o["hfov"]))
    glass, behind = float(o["glass"]), float(o["behind"])
    f = 0.5 * width / math.tan(0.5 * hfov)
    metres_per_pixel = glass / f
    scene = reference_scene(width, height, o["spp"], threads=o["threads"], max_bounces=16,
                            diffuse_bounces=0, caustics=True)

    # Camera at the origin, identity rotation: looks down -Z, +Y up.
    cam_data = bpy.data.cameras.new("cam")
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.angle = hfov
    cam_data.clip_start = 1e-4
    cam_data.clip_end = 1e4
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam

    # World: uniform room.
    world = bpy.data.worlds.new("room")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    r = float(o["room"])
    bg.inputs["Color"].default_value = (r, r, r, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.world = world

    # Background plane filling the frame at z = -(glass + behind).
    z_b = glass + behind
    half_w = z_b * math.tan(0.5 * hfov)
    half_h = half_w * height / width
    mesh = bpy.data.meshes.new("background")
    mesh.from_pydata([(-half_w, -half_h, -z_b), (half_w, -half_h, -z_b), (half_w, half_h, -z_b),
                      (-half_w, half_h, -z_b)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="uv")
    for loop, coord in zip(uv.data, [(0, 0), (1, 0), (1, 1), (0, 1)]):
        loop.uv = coord
    plane = bpy.data.objects.new("background", mesh)
    scene.collection.objects.link(plane)
    mat = bpy.data.materials.new("emit")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    emit = nodes.new("ShaderNodeEmission")
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = bpy.data.images.load(o["background"])
    tex.image.colorspace_settings.name = "Non-Color"
    tex.interpolation = "Linear"
    tex.extension = "EXTEND"
    links.new(tex.outputs["Color"], emit.inputs["Color"])
    emit.inputs["Strength"].default_value = 1.0
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    plane.data.materials.append(mat)

    # The droplet: a sphere cut by the glass plane, closed by its flat base.
    cu, cv = (float(v) for v in o["cap-centre"].split(","))
    R = float(o["cap-radius"]) * metres_per_pixel
    cap = float(o["cap-height"]) * metres_per_pixel
    centre = Vector(((cu - 0.5 * width) * metres_per_pixel, -(cv - 0.5 * height) * metres_per_pixel,
                     -glass - (R - cap)))
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=192, v_segments=96, radius=R)
    bmesh.ops.translate(bm, verts=bm.verts, vec=centre)
    cut = bmesh.ops.bisect_plane(bm, geom=bm.verts[:] + bm.edges[:] + bm.faces[:],
                                 plane_co=Vector((0, 0, -glass)), plane_no=Vector((0, 0, 1)),
                                 clear_inner=True)
    boundary = [e for e in bm.edges if e.is_boundary]
    bmesh.ops.holes_fill(bm, edges=boundary, sides=0)
    bmesh.ops.recalc_face_normals(bm, faces=bm.faces)
    for face in bm.faces:
        face.smooth = abs(face.normal.z + 1.0) > 1e-6  # the base stays flat
    drop_mesh = bpy.data.meshes.new("drop")
    bm.to_mesh(drop_mesh)
    bm.free()
    drop = bpy.data.objects.new("drop", drop_mesh)
    scene.collection.objects.link(drop)
    water = water_material(o["ior"])
    drop.data.materials.append(water)

    scene.render.filepath = o["out"]
    bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    main()
