# SPDX-License-Identifier: Apache-2.0
"""Shaded preview of droplet meshes (an OBJ from `dfxtool ... -o drops.obj`) with
headless Blender, seen by the dfxtool camera (pinhole at the origin looking down
-Z, +Y up; docs/design.md §1), so the picture registers with the photo.

blender -b -P plugins/smooth/render_droplets_blender.py -- drops.obj out.png \
        WIDTH HEIGHT HFOV_DEGREES [PITCH_DEGREES ROLL_DEGREES]

Workbench engine, studio light, transparent film (composite it over the photo
with `oiiotool photo.png out.png --over`, or the other way round).

Oblique view for a closer look at the shapes: set DFX_EYE="x,y,z" and
DFX_TARGET="x,y,z" (dfxtool world frame, metres); the camera then sits at the
eye and looks at the target (+Y up), with the same horizontal field of view.
"""
import os
import math
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
obj_path, out_path = argv[0], argv[1]
width, height, hfov = int(argv[2]), int(argv[3]), float(argv[4])
pitch = float(argv[5]) if len(argv) > 5 else 0.0
roll = float(argv[6]) if len(argv) > 6 else 0.0

bpy.ops.wm.read_factory_settings(use_empty=True)
# OBJ is +Y up, -Z forward: Blender maps (x, y, z) -> (x, -z, y).
bpy.ops.wm.obj_import(filepath=obj_path, forward_axis="NEGATIVE_Z", up_axis="Y")
for ob in bpy.context.scene.objects:
    if ob.type == "MESH":
        for poly in ob.data.polygons:
            poly.use_smooth = True

cam_data = bpy.data.cameras.new("dfx_camera")
cam_data.sensor_fit = "HORIZONTAL"
cam_data.angle = math.radians(hfov)
cam_data.clip_start = 1e-4
cam_data.clip_end = 100.0
cam = bpy.data.objects.new("dfx_camera", cam_data)
bpy.context.scene.collection.objects.link(cam)
# dfxtool: world_from_camera = R_pitch(about X) * R_roll(about view axis); in
# Blender's frame the looking-forward camera is rotated +90 deg about X first.
cam.rotation_mode = "XYZ"
cam.rotation_euler = (math.radians(90.0 + pitch), math.radians(roll), 0.0)
cam.location = (0.0, 0.0, 0.0)
if os.environ.get("DFX_EYE") and os.environ.get("DFX_TARGET"):
    import mathutils

    def blender_point(text):
        x, y, z = (float(v) for v in text.split(","))
        return mathutils.Vector((x, -z, y))

    eye, target = blender_point(os.environ["DFX_EYE"]), blender_point(os.environ["DFX_TARGET"])
    cam.location = eye
    cam.rotation_euler = (target - eye).to_track_quat("-Z", "Z").to_euler()
scene = bpy.context.scene
scene.camera = cam
scene.render.engine = "BLENDER_WORKBENCH"
scene.display.shading.light = "STUDIO"
scene.display.shading.color_type = "SINGLE"
scene.display.shading.single_color = (0.75, 0.85, 1.0)
scene.display.shading.show_specular_highlight = True
scene.render.film_transparent = True
scene.render.resolution_x = width
scene.render.resolution_y = height
scene.render.resolution_percentage = 100
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGBA"
scene.render.filepath = out_path
bpy.ops.render.render(write_still=True)
