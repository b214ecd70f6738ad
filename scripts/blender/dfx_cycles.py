# SPDX-License-Identifier: Apache-2.0
"""What every DropletFX Cycles reference scene shares (imported by
scripts/blender/*_scene.py and tests/glasstemplate/cycles_pane_scene.py):
the `-- --key value` options, a Cycles scene set up for reference renders
(CPU, fixed seed, no adaptive sampling, no denoising, no clamping, box filter of
1 px, Standard view, float EXR), and water (Glass BSDF, sharp)."""
import sys

import bpy


def script_options(defaults):
    """`blender ... -P script.py -- --key value ...` → dict, starting from defaults."""
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    opts = dict(defaults)
    for i in range(0, len(argv) - 1, 2):
        opts[argv[i].lstrip("-")] = argv[i + 1]
    return opts


def reference_scene(width, height, spp, threads=None, max_bounces=16, diffuse_bounces=2,
                    caustics=True):
    """A fresh factory scene rendering with Cycles for reference images."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = int(spp)
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.max_bounces = max_bounces
    cy.diffuse_bounces = diffuse_bounces
    cy.glossy_bounces = max_bounces
    cy.transmission_bounces = max_bounces
    cy.transparent_max_bounces = max_bounces
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = 0.0
    cy.blur_glossy = 0.0
    cy.caustics_reflective = caustics
    cy.caustics_refractive = caustics
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 1.0
    cy.seed = 1
    if threads is not None:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = int(threads)
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.image_settings.exr_codec = "ZIP"
    return scene


def water_material(ior=1.333, name="water"):
    """Clear water: a sharp Glass BSDF of the given IOR, white."""
    water = bpy.data.materials.new(name)
    water.use_nodes = True
    nodes, links = water.node_tree.nodes, water.node_tree.links
    nodes.clear()
    glass = nodes.new("ShaderNodeBsdfGlass")
    glass.distribution = "SHARP"
    glass.inputs["IOR"].default_value = float(ior)
    glass.inputs["Color"].default_value = (1, 1, 1, 1)
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(glass.outputs["BSDF"], out.inputs["Surface"])
    return water
