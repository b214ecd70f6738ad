# SPDX-License-Identifier: Apache-2.0
"""Cycles reference renders of the DropletRender comparison scenes.

Run headless:
  blender -b --factory-startup -P scripts/blender/render_droplet_scene.py -- \
      --scene a|b --mesh MESH.txt --pano PANO.exr --out OUT.exr --spp N \
      [--res 160x120] [--caustics 0|1]

The scenes are the ones bench/dropletrender_bench.cpp renders with DropletRender
(`--scene=a|b`), rebuilt in Blender's frame. Frames: DropletFX is +Y up and its
lat-long lookup is OIIO's `latlong_up = "y"`; a Blender world direction (x, y, z)
reads the same equirectangular texel as our direction (y, z, x)
(docs/design.md §11). So every world point/direction (x, y, z)
of ours is placed at Blender (z, x, y) — a proper rotation — and the panorama
needs no rotation. The droplet mesh comes from the bench already in that frame.

(a) water sphere r = 0.12 m at (0, 0, -0.5) in the panorama, camera hfov 40°.
(b) the same camera pitched -35°, a diffuse plane y = -0.25 (albedo 0.5), a
    resting cap (mesh file), a sun of irradiance 3 (Blender's sun strength is
    irradiance in W/m², our E_sun) towards (-0.6, 0.7, 0.3), angle 0.53°.
(c) scene (b) with a water hemisphere (mesh file) under a uniform sky of
    radiance (0.30, 0.35, 0.45) instead of the panorama.
Water: Glass BSDF, sharp, IOR 1.333. The mesh file's base lies 0.1 mm below
the plane, so the plane under the droplet is inside the water (wet contact).
Film: box filter 1 px, Standard view, linear float EXR.
Caustics (`--caustics 1`, the default): Cycles' glass blocks shadow rays, so
sunlight through the water reaches the plane by manifold next-event
estimation (the droplet casts, the plane receives and the sun makes shadow
caustics) plus refractive/reflective caustic paths; light the plane sends back
into the water and that the surface traps needs diffuse bounces (8).
`--caustics 0` turns all of it off, matching DropletRender's caustics=0.
"""
import math
import os
import sys

import bpy
from mathutils import Matrix, Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dfx_cycles import reference_scene, script_options, water_material  # noqa: E402


def args():
    return script_options({"scene": "a", "mesh": "", "pano": "", "out": "/tmp/cycles.exr",
                           "spp": "256", "res": "160x120", "caustics": "1", "threads": "2",
                           "seed": "1", "sun": "1", "sky": "1", "sun_angle": "0.53",
                           "mnee": "1", "border": "", "focus": "", "aperture": ""})


def ours_to_blender(v):
    return Vector((v[2], v[0], v[1]))


def main():
    o = args()
    width, height = (int(x) for x in o["res"].split("x"))
    caustics = o["caustics"] == "1"
    scene = reference_scene(width, height, o["spp"], threads=o["threads"], max_bounces=32,
                            diffuse_bounces=8 if caustics else 2, caustics=caustics)
    scene.cycles.seed = int(o.get("seed", "1"))

    world = bpy.data.worlds.new("sky")
    scene.world = world
    world.use_nodes = True
    nodes = world.node_tree.nodes
    if o["scene"] == "c":
        # World: a uniform sky of radiance L.
        k = float(o["sky"])
        nodes["Background"].inputs["Color"].default_value = (0.30 * k, 0.35 * k, 0.45 * k, 1.0)
    else:
        # World: the panorama, equirectangular, strength 1.
        env = nodes.new("ShaderNodeTexEnvironment")
        env.image = bpy.data.images.load(o["pano"])
        env.image.colorspace_settings.name = "Linear"
        env.interpolation = "Linear"
        env.projection = "EQUIRECTANGULAR"
        world.node_tree.links.new(env.outputs["Color"], nodes["Background"].inputs["Color"])
    nodes["Background"].inputs["Strength"].default_value = 1.0

    # Camera at the origin: our camera looks down -Z with +Y up, pitched about +X.
    pitch = math.radians(-35.0 if o["scene"] in ("b", "c") else 0.0)
    forward = (0.0, math.sin(pitch), -math.cos(pitch))
    up = (0.0, math.cos(pitch), math.sin(pitch))
    right = (1.0, 0.0, 0.0)
    cam_data = bpy.data.cameras.new("cam")
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.angle = math.radians(40.0)
    cam_data.clip_start = 1e-3
    if o["focus"] and o["aperture"]:
        # Thin lens: Cycles' lens radius is lens_mm / 1000 / (2 f-stop) metres and it
        # focuses on the plane at focus_distance along the view axis, as ours does.
        cam_data.dof.use_dof = True
        cam_data.dof.focus_distance = float(o["focus"])
        cam_data.dof.aperture_fstop = cam_data.lens / 1000.0 / (2.0 * float(o["aperture"]))
        cam_data.dof.aperture_blades = 0  # a round aperture
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    bx, by, bz = ours_to_blender(right), ours_to_blender(up), ours_to_blender([-c for c in forward])
    cam.matrix_world = Matrix(((bx.x, by.x, bz.x, 0), (bx.y, by.y, bz.y, 0),
                               (bx.z, by.z, bz.z, 0), (0, 0, 0, 1)))
    scene.camera = cam

    water = water_material(1.333)

    verts, faces = [], []
    if o["mesh"]:
        with open(o["mesh"]) as f:
            for line in f:
                parts = line.split()
                if parts and parts[0] == "v":
                    verts.append(tuple(float(x) for x in parts[1:4]))
                elif parts and parts[0] == "f":
                    faces.append(tuple(int(x) for x in parts[1:4]))
    mesh = bpy.data.meshes.new("droplet")
    if verts:
        mesh.from_pydata(verts, [], faces)
    else:  # scene (a) without a mesh file: an analytic-quality UV sphere
        import bmesh
        bm = bmesh.new()
        bmesh.ops.create_uvsphere(bm, u_segments=256, v_segments=128, radius=0.12)
        bm.to_mesh(mesh)
        bm.free()
    mesh.update()
    for poly in mesh.polygons:
        poly.use_smooth = True
    mesh.use_auto_smooth = True
    mesh.auto_smooth_angle = math.radians(50.0)  # keeps the contact crease sharp
    drop = bpy.data.objects.new("droplet", mesh)
    if not verts:
        drop.location = ours_to_blender((0.0, 0.0, -0.5))
    drop.data.materials.append(water)
    drop.cycles.is_caustics_caster = caustics and o["mnee"] == "1"
    scene.collection.objects.link(drop)

    if o["scene"] in ("b", "c"):
        # Diffuse plane y = -0.25 (ours) = Blender z = -0.25, albedo 0.5.
        bpy.ops.mesh.primitive_plane_add(size=20.0, location=(0, 0, -0.25))
        plane = bpy.context.active_object
        mat = bpy.data.materials.new("leaf")
        mat.use_nodes = True
        mn = mat.node_tree.nodes
        mn.clear()
        diffuse = mn.new("ShaderNodeBsdfDiffuse")
        diffuse.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1)
        diffuse.inputs["Roughness"].default_value = 0.0
        mout = mn.new("ShaderNodeOutputMaterial")
        mat.node_tree.links.new(diffuse.outputs["BSDF"], mout.inputs["Surface"])
        plane.data.materials.append(mat)
        plane.cycles.is_caustics_receiver = caustics and o["mnee"] == "1"
        # The sun: light travels along -l; a Blender sun shines along its local -Z.
        l = Vector((-0.6, 0.7, 0.3)).normalized()
        lb = ours_to_blender(l)
        sun_data = bpy.data.lights.new("sun", type="SUN")
        sun_data.energy = 3.0 * float(o["sun"])
        sun_data.angle = math.radians(float(o["sun_angle"]))
        sun_data.cycles.is_caustics_light = caustics and o["mnee"] == "1"
        sun = bpy.data.objects.new("sun", sun_data)
        sun.rotation_mode = "QUATERNION"
        sun.rotation_quaternion = Vector((0, 0, 1)).rotation_difference(lb)
        scene.collection.objects.link(sun)

    if o["border"]:
        # Render only this part (fractions x0,x1,y0,y1 of the frame, y up as
        # Blender counts); the rest of the image stays black.
        x0, x1, y0, y1 = (float(v) for v in o["border"].split(","))
        scene.render.use_border = True
        scene.render.use_crop_to_border = False
        scene.render.border_min_x, scene.render.border_max_x = x0, x1
        scene.render.border_min_y, scene.render.border_max_y = y0, y1
    scene.render.filepath = o["out"]
    bpy.ops.render.render(write_still=True)


main()
