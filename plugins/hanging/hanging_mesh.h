// SPDX-License-Identifier: Apache-2.0
// The hanging-droplet model (paper §5.1, docs/design.md §8.3): a raised-cosine
// bell of m slices and n levels hanging under its attachment ring. World
// frame, metres, +Y up (docs/design.md §1).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Imath/ImathVec.h>

#include <dfx/mesh.h>

#include "pendant_profile.h"

namespace dfx {

/// docs/design.md §8.3: r_i = w_i·|(r/π)·asin(2 cos α − 1) − r/2|, w_i = 1 + (ε − 1) cos α,
/// α the polar angle from the apex (α = π/2 at the attachment ring).
double hanging_level_radius(double r, double alpha, double epsilon);

/// The model in world units: attachment centre `attach`, ring radius r
/// (metres), ring perpendicular to gravity (world −Y), apex at depth r below
/// the ring. m·n + 1 vertices: n rings of m (level i at α_i = (π/2)(n−i+1)/n,
/// depth r·cos α_i, radius r_i) and the apex; closed at the ring by a flat cap
/// (no extra vertex). Contact vertices = the ring; crease edges = the ring.
/// False (with `why`) for ε outside [1, 2], m < 3 or n < 1.
bool build_hanging_mesh(const Imath::V3d& attach, double r, double epsilon, int slices, int levels,
    TriangleMesh& mesh, std::string* why);

/// World height y of the solid on the vertical line through (x, z); false
/// when there is none.
using SurfaceHeight = std::function<bool(double x, double z, double& y)>;

/// A drop attached under a solid (plugins/heightfield/README.md,
/// HangingDropletGen): the surface of revolution of `profile` (apex at the
/// bottom) about the vertical line through `top`, hung along world −Y with the
/// profile's height `top_height` (the contact ring of a horizontal underside)
/// at the height of `top`. `profile` may go on past that height (the same free
/// surface curving back over the top): each of the m slices is cut where it
/// first meets the solid (`surface`), or, if it ends below the solid, extended
/// straight up to it, so the contact ring lies on the solid; the top is closed
/// by the wetted patch — the solid itself, sampled on `cap_rings` − 1 inner
/// rings and a centre vertex — not by a plane. n levels per slice. Vertices:
/// n·m side + apex + (cap_rings − 1)·m + centre. Contact vertices = ring +
/// patch, crease edges = ring. `extended` (optional) gets the largest straight
/// extension (metres). False (with `why`) for m < 3, n < 1, cap_rings < 1, a
/// profile of < 2 points or a surface that cannot be sampled.
bool build_attached_hanging_mesh(const Imath::V3d& top, const std::vector<PendantPoint>& profile,
    double top_height, const SurfaceHeight& surface, int slices, int levels, int cap_rings,
    TriangleMesh& mesh, double* extended, std::string* why);

} // namespace dfx
