// SPDX-License-Identifier: Apache-2.0
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <OpenImageIO/strutil.h>

#include <dfx/layouts.h>
#include <dfx/metadata.h>

#include "renderer.h"

namespace dfx::render {

// --- Setup -------------------------------------------------------------------

int
find_channel(const ImageSpec& spec, const char* name)
{
    return spec.channelindex(name);
}

bool
read_channels(const ImageBuf& buf, const std::vector<int>& channels, std::vector<float>& out)
{
    const ImageSpec& spec = buf.spec();
    const size_t n = size_t(spec.width) * spec.height;
    std::vector<float> all(n * spec.nchannels);
    if (!buf.get_pixels(buf.roi(), OIIO::TypeFloat, all.data()))
        return false;
    out.resize(n * channels.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i)
            for (size_t c = 0; c < channels.size(); ++c)
                out[i * channels.size() + c]
                    = channels[c] >= 0 ? all[i * spec.nchannels + channels[c]] : 0.0f;
    });
    return true;
}

// setup's steps, in its order.

// The sun (explicit parameters override the solve's metadata, docs/design.md
// §1) and the sky irradiance of the solve, in DropletFX's world (dfx_from_scene turns the
// scene's sundir= into it); the sample-count scale of the cone rays.
bool
Renderer::setup_sun(const ImageSpec& ss, const Imath::M33d& dfx_from_scene,
    std::vector<std::string>& warnings, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    std::vector<float> esun, sundir;
    if (m_settings.esun)
        esun = { m_settings.esun->x, m_settings.esun->y, m_settings.esun->z };
    if (m_settings.sundir) {
        const Imath::V3d d = apply(dfx_from_scene, Imath::V3d(*m_settings.sundir));
        sundir = { float(d.x), float(d.y), float(d.z) };
    }
    if (esun.empty() && !get_float_array(ss, "dfx:Esun", esun, 3))
        return fail("solve has no dfx:Esun metadata and no esun= was given");
    if (sundir.empty() && !get_float_array(ss, "dfx:sundir", sundir, 3))
        return fail("solve has no dfx:sundir metadata and no sundir= was given");
    m_esun = V3f(esun[0], esun[1], esun[2]);
    m_sundir = V3f(sundir[0], sundir[1], sundir[2]);
    if (!finite3(m_esun) || std::min({ m_esun.x, m_esun.y, m_esun.z }) < 0.0f)
        return fail("E_sun must be finite and non-negative");
    if (!finite3(m_sundir) || m_sundir.length() < 1e-6f)
        return fail("the sun direction is zero or not finite");
    m_sundir.normalize();
    m_alpha = ss.get_float_attribute("dfx:alpha", 1.0f);
    std::vector<float> lenv;
    if (m_settings.sky == RenderSky::Solve) {
        if (get_float_array(ss, "dfx:Lenv", lenv, 3)) {
            m_use_solve_sky = true;
            m_lenv = V3f(lenv[0], lenv[1], lenv[2]);
            m_skydome = ss.get_string_attribute("dfx:Cmodel") == "skydome";
            if (!finite3(m_lenv))
                return fail("solve: dfx:Lenv is not finite");
        } else {
            warnings.push_back("solve has no dfx:Lenv: the sky irradiance comes from the "
                               "panorama's SH (sky=sh)");
        }
    }
    {
        const int spp = std::max(1, m_settings.spp);
        const int sx = std::max(1, int(std::lround(std::sqrt(double(spp)))));
        m_sample_scale = double(sx * ((spp + sx - 1) / sx)) / 16.0;
        m_cone_rays
            = std::max(1, int(std::lround(std::max(1, m_settings.env_rays) * m_sample_scale)));
    }
    m_sun_half_angle = 0.5f * m_settings.sun_diameter * k_pi_f / 180.0f;
    m_sun_cos_half = std::cos(m_sun_half_angle);
    const float sun_solid_angle = 2.0f * k_pi_f * (1.0f - m_sun_cos_half);
    m_sun_radiance = sun_solid_angle > 0 ? m_esun / sun_solid_angle : V3f(0);

    return true;
}

// The environment: the sanitised panorama turned to the camera's yaw
// (scene_yaw_degrees: the posed camera's, 0 without a pose), its bright
// lights and SH from dfx:sh9_residual / dfx:sh9, or projected here.
bool
Renderer::setup_environment(const ImageBuf& env, double scene_yaw_degrees,
    std::vector<std::string>& warnings, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    std::string why;
    if (!m_env.load(env, &why))
        return fail("env: " + why);
    // The map is the scene's: its yaw in DropletFX's world is env_yaw less the
    // camera's yaw (both about +Y).
    m_env.set_yaw((double(m_settings.env_yaw) - scene_yaw_degrees) * k_pi / 180.0);
    const Imath::M33d world_from_pano = m_env.pano_from_world().transposed();
    if (m_env.bad_texels())
        warnings.push_back("env: " + std::to_string(m_env.bad_texels())
            + " texel(s) were NaN, infinite or negative and were set to 0");
    std::vector<float> dirs, power, sh27;
    const int lights = env.spec().get_int_attribute("dfx:bright_lights", 0);
    if (!m_env.bad_texels() && get_float_array(env.spec(), "dfx:sh9_residual", sh27, 27)
        && (lights == 0
            || (get_float_array(env.spec(), "dfx:bright_light_dirs", dirs, 3 * lights)
                && get_float_array(env.spec(), "dfx:bright_light_power", power, 3 * lights)))) {
        for (int j = 0; j < lights; ++j) {
            const V3f d(dirs[3 * j], dirs[3 * j + 1], dirs[3 * j + 2]);
            const V3f w(power[3 * j], power[3 * j + 1], power[3 * j + 2]);
            if (finite3(d) && finite3(w) && d.length() > 0.5f) {
                m_bright_dirs.push_back(V3f(apply(world_from_pano, Imath::V3d(d.normalized()))));
                m_bright_power.push_back(w);
            }
        }
    } else if (!get_float_array(env.spec(), "dfx:sh9", sh27, 27) || m_env.bad_texels()) {
        sh27.clear();
        if (!m_env.project_sh9(m_sh9, &why))
            return fail("env: " + why);
    }
    // dfx:sh9 / dfx:sh9_residual: coefficient-major, L00.RGB, L1-1.RGB, ...
    for (size_t k = 0; k < 9 && sh27.size() == 27; ++k)
        m_sh9[k] = Imath::V3d(sh27[3 * k], sh27[3 * k + 1], sh27[3 * k + 2]);
    for (auto& coefficient : m_sh9)
        for (int c = 0; c < 3; ++c)
            if (!std::isfinite(coefficient[c]))
                coefficient[c] = 0.0;

    return true;
}

// The per-pixel proxy data (normal, position, coverage) and the solve's
// albedo and specular k, sanitised, then the sky visibility.
bool
Renderer::read_pixel_data(const ImageBuf& proxy, const ImageBuf& solve,
    const std::vector<int>& proxy_channels, const std::vector<int>& solve_channels,
    std::vector<std::string>& warnings, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    std::vector<float> px, sv;
    if (!read_channels(proxy, proxy_channels, px))
        return fail("proxy: cannot read pixels");
    if (!read_channels(solve, solve_channels, sv))
        return fail("solve: cannot read pixels");
    const size_t n = size_t(m_width) * m_height;
    m_pix_n.resize(n);
    m_pix_p.resize(n);
    m_pix_albedo.resize(n);
    m_pix_a.resize(n);
    m_pix_k.resize(n);
    std::atomic<size_t> bad_count { 0 };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& range) {
        size_t bad = 0;
        for (size_t i = range.begin(); i != range.end(); ++i) {
            const float* q = &px[7 * i];
            V3f nn(q[0], q[1], q[2]), pp(q[3], q[4], q[5]);
            float a = q[6];
            if (!finite3(nn) || !finite3(pp) || !std::isfinite(a) || nn.length() < 1e-6f)
                a = 0.0f;
            a = std::clamp(a, 0.0f, 1.0f);
            if (a > 0.0f) {
                nn.normalize();
            } else {
                nn = V3f(0);
                pp = V3f(0);
            }
            m_pix_n[i] = nn;
            m_pix_p[i] = pp;
            m_pix_a[i] = a;
            V3f alb(sv[4 * i], sv[4 * i + 1], sv[4 * i + 2]);
            float k = sv[4 * i + 3];
            if (!finite3(alb) || !std::isfinite(k)) {
                alb = V3f(0);
                k = 0;
                ++bad;
            }
            for (int c = 0; c < 3; ++c)
                alb[c] = std::clamp(alb[c], 0.0f, 1.0f);
            m_pix_albedo[i] = alb;
            m_pix_k[i] = m_settings.specular ? std::max(0.0f, k) : 0.0f;
        }
        bad_count += bad;
    });
    const size_t bad = bad_count;
    if (bad)
        warnings.push_back("solve: " + std::to_string(bad)
            + " pixel(s) with non-finite albedo/specular were set to 0");
    if (!read_sky_visibility(solve, error))
        return false;
    m_pix_caustic.assign(n, V3f(0));

    return true;
}

bool
Renderer::setup(const ImageBuf& photo, const ImageBuf& proxy, const ImageBuf& solve,
    const ImageBuf& env, const MeshList& drops, std::vector<std::string>& warnings,
    std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    const ImageSpec &ps = photo.spec(), &xs = proxy.spec(), &ss = solve.spec();
    m_width = ps.width;
    m_height = ps.height;
    if (ps.nchannels < 3)
        return fail("photo has " + std::to_string(ps.nchannels) + " channel(s); RGB is needed");
    if (xs.width != m_width || xs.height != m_height)
        return fail("proxy is " + std::to_string(xs.width) + "x" + std::to_string(xs.height)
            + " but the photo is " + std::to_string(m_width) + "x" + std::to_string(m_height));
    if (ss.width != m_width || ss.height != m_height)
        return fail("solve is " + std::to_string(ss.width) + "x" + std::to_string(ss.height)
            + " but the photo is " + std::to_string(m_width) + "x" + std::to_string(m_height));
    std::array<int, k_proxy_layout.size()> proxy_index;
    std::string why_layout;
    if (!find_layout_channels(xs, k_proxy_layout, proxy_index, &why_layout))
        return fail("proxy " + why_layout);
    const std::vector<int> proxy_channels(proxy_index.begin(), proxy_index.end());
    // The albedo texture is needed; specular.k is optional (0 without it).
    std::vector<int> solve_channels;
    for (int k : { k_solve_albedo_r, k_solve_albedo_g, k_solve_albedo_b, k_solve_specular })
        solve_channels.push_back(find_channel(ss, k_solve_layout.channels[size_t(k)]));
    for (int c = 0; c < 3; ++c)
        if (solve_channels[c] < 0)
            return fail(std::string("solve has no channel '") + k_solve_layout.channels[size_t(c)]
                + "' (the " + k_solve_layout.name + " layout from " + k_solve_layout.made_by + ")");

    // A camera placed in a scene (dfx:world_from_camera on the proxy): the
    // meshes, sundir= and the panorama are the scene's, turned and moved into
    // DropletFX's camera-centred world here (dfx/camera.h CameraPose).
    CameraPose pose;
    bool posed = false;
    {
        std::string why;
        if (!get_pose_metadata(xs, pose, posed, &why))
            return fail("proxy: " + why);
    }
    const Imath::M33d dfx_from_scene = pose.scene_from_dfx_rotation().transposed();

    // Sun: explicit parameters override the solve's metadata (docs/design.md §1).
    if (!setup_sun(ss, dfx_from_scene, warnings, error))
        return false;

    // Camera from the proxy (else the solve), as ProxyGeometry stored it.
    double hfov = 0, pitch = 0, roll = 0;
    if (!get_camera_metadata(xs, hfov, pitch, roll) && !get_camera_metadata(ss, hfov, pitch, roll))
        return fail("proxy has no camera metadata (dfx:hfov, dfx:pitch, dfx:roll)");
    // The lens of the photo's display window; the proxy was made on the same.
    if (xs.x != ps.x || xs.y != ps.y || xs.full_x != ps.full_x || xs.full_y != ps.full_y
        || xs.full_width != ps.full_width || xs.full_height != ps.full_height)
        return fail(OIIO::Strutil::fmt::format(
            "the proxy's windows (data origin {},{}, display {}x{}{:+d}{:+d}) differ from the "
            "photo's (data origin {},{}, display {}x{}{:+d}{:+d}): make the proxy on this photo",
            xs.x, xs.y, xs.full_width, xs.full_height, xs.full_x, xs.full_y, ps.x, ps.y,
            ps.full_width, ps.full_height, ps.full_x, ps.full_y));
    m_camera = make_camera(ps, hfov, pitch, roll);
    m_plane_tolerance = float(4.0 / std::max(1e-9, m_camera.focal_pixels));
    if (!setup_lens(ps, xs, warnings, error))
        return false;

    if (!setup_environment(env, pose.yaw_degrees, warnings, error))
        return false;
    if (m_settings.backplate)
        m_backplate.load(photo);
    if (!read_pixel_data(proxy, solve, proxy_channels, solve_channels, warnings, error))
        return false;

    if (!m_device.ok())
        return fail(m_device.take_errors());
    if (posed) {
        MeshList local = drops;
        transform_meshes(local, pose.dfx_from_scene());
        if (!add_droplets(local, warnings, error))
            return false;
    } else if (!add_droplets(drops, warnings, error)) {
        return false;
    }
    if (!build_proxy(error))
        return false;
    for (const DropletGeometry& d : m_droplets) {
        const V3f c = 0.5f * (d.box_min + d.box_max);
        float r = 0;
        for (size_t i = 0; i < d.vertex_count; ++i)
            r = std::max(r, (load3(&d.positions[3 * i]) - c).length());
        m_sphere_centre.push_back(c);
        m_sphere_radius.push_back(r * 1.001f + 1e-7f);
    }
    commit_scenes();
    const std::string embree = m_device.take_errors();
    if (!embree.empty())
        return fail(embree);
    mark_wet_pixels();
    m_stats_proxy_triangles = m_proxy_indices.size() / 3;
    if (m_droplets.size() > 1)
        check_overlaps(warnings);
    return true;
}

bool
Renderer::build_proxy(std::string* error)
{
    // One vertex per covered pixel centre, two triangles per covered 2×2 quad,
    // only in the region light through the droplets can reach: each droplet's
    // screen box and the box of its shadow on the local tangent plane, both
    // grown by max(48 px, 1.5 × the box size). (A full 1080p proxy is 4 M
    // triangles; rays that leave this region see the panorama.)
    std::vector<uint8_t> region(size_t(m_width) * m_height, m_settings.trace_all ? 1 : 0);
    auto fill = [&](double x0, double y0, double x1, double y1) {
        const double grow = std::min(
            4.0 * (m_width + m_height), std::max(48.0, 1.5 * std::max(x1 - x0, y1 - y0)));
        x0 = std::clamp(x0 - grow, -2.0, m_width + 2.0),
        x1 = std::clamp(x1 + grow, -2.0, m_width + 2.0);
        y0 = std::clamp(y0 - grow, -2.0, m_height + 2.0),
        y1 = std::clamp(y1 + grow, -2.0, m_height + 2.0);
        const int ix0 = std::max(0, int(std::floor(x0))), iy0 = std::max(0, int(std::floor(y0))),
                  ix1 = std::min(m_width - 1, int(std::ceil(x1))),
                  iy1 = std::min(m_height - 1, int(std::ceil(y1)));
        if (ix0 > ix1 || iy0 > iy1)
            return; // off screen
        for (int y = iy0; y <= iy1; ++y)
            std::fill(region.begin() + size_t(y) * m_width + ix0,
                region.begin() + size_t(y) * m_width + ix1 + 1, 1);
    };
    for (const DropletGeometry& d : m_droplets) {
        const double x0 = d.screen_x0, y0 = d.screen_y0, x1 = d.screen_x1, y1 = d.screen_y1;
        double sx0 = 1e30, sy0 = 1e30, sx1 = -1e30, sy1 = -1e30;
        if (d.behind) {
            std::fill(region.begin(), region.end(), 1);
            break;
        }
        if (x1 < x0)
            continue;
        fill(x0, y0, x1, y1);
        // Shadow on the tangent plane of the proxy under the droplet's box centre.
        const int cx = std::clamp(int(0.5 * (x0 + x1)), 0, m_width - 1),
                  cy = std::clamp(int(0.5 * (y0 + y1)), 0, m_height - 1);
        const size_t ci = size_t(cy) * m_width + cx;
        const float l_dot_n = m_sundir.dot(m_pix_n[ci]);
        if (m_pix_a[ci] <= 0.0f || l_dot_n < 0.05f)
            continue;
        for (size_t i = 0; i < d.vertex_count; ++i) {
            const V3f p = load3(&d.positions[3 * i]);
            const float t = (p - m_pix_p[ci]).dot(m_pix_n[ci]) / l_dot_n;
            const V3f q = p - t * m_sundir;
            double sx, sy;
            if (m_camera.project(Imath::V3d(q.x, q.y, q.z), sx, sy))
                sx0 = std::min(sx0, sx), sy0 = std::min(sy0, sy), sx1 = std::max(sx1, sx),
                sy1 = std::max(sy1, sy);
        }
        if (sx1 >= sx0)
            fill(sx0, sy0, sx1, sy1);
    }
    std::vector<int> vertex_of(size_t(m_width) * m_height, -1);
    size_t count = 0;
    for (size_t i = 0; i < vertex_of.size(); ++i)
        if (m_pix_a[i] > 0.0f && region[i])
            vertex_of[i] = int(count++);
    m_proxy_positions.assign(3 * (count + 1), 0.0f);
    m_proxy_normals.assign(3 * (count + 1), 0.0f);
    m_proxy_albedo.assign(3 * (count + 1), 0.0f);
    m_proxy_k.assign(count + 1, 0.0f);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, vertex_of.size(), 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const int v = vertex_of[i];
            if (v < 0)
                continue;
            for (int c = 0; c < 3; ++c) {
                m_proxy_positions[3 * v + c] = m_pix_p[i][c];
                m_proxy_normals[3 * v + c] = m_pix_n[i][c];
                m_proxy_albedo[3 * v + c] = m_pix_albedo[i][c];
            }
            m_proxy_k[v] = m_pix_k[i];
        }
    });
    // Two triangles per covered quad, rows in order (a count pass, then a fill).
    auto quad = [&](int x, int y, uint32_t* t) {
        const int a = vertex_of[size_t(y) * m_width + x],
                  b = vertex_of[size_t(y) * m_width + x + 1],
                  c = vertex_of[size_t(y + 1) * m_width + x],
                  d = vertex_of[size_t(y + 1) * m_width + x + 1];
        if (a < 0 || b < 0 || c < 0 || d < 0)
            return false;
        if (t) {
            t[0] = uint32_t(a), t[1] = uint32_t(c), t[2] = uint32_t(b);
            t[3] = uint32_t(b), t[4] = uint32_t(c), t[5] = uint32_t(d);
        }
        return true;
    };
    const int rows = std::max(0, m_height - 1);
    std::vector<size_t> row_start(size_t(rows) + 1, 0);
    tbb::parallel_for(0, rows, [&](int y) {
        size_t quads = 0;
        for (int x = 0; x + 1 < m_width; ++x)
            quads += quad(x, y, nullptr);
        row_start[size_t(y) + 1] = quads;
    });
    for (int y = 0; y < rows; ++y)
        row_start[size_t(y) + 1] += row_start[size_t(y)];
    m_proxy_indices.resize(6 * row_start[size_t(rows)]);
    tbb::parallel_for(0, rows, [&](int y) {
        uint32_t* t = m_proxy_indices.data() + 6 * row_start[size_t(y)];
        for (int x = 0; x + 1 < m_width; ++x)
            if (quad(x, y, t))
                t += 6;
    });
    return true;
}

bool
Renderer::add_droplets(
    const MeshList& drops, std::vector<std::string>& warnings, std::string* error)
{
    // Each droplet on its own (in parallel); warnings and geometry are kept in
    // input order.
    std::vector<std::vector<std::string>> notes(drops.size());
    std::vector<DropletGeometry> built(drops.size());
    std::vector<uint8_t> usable(drops.size(), 0);
    tbb::parallel_for(size_t(0), drops.size(), [&](size_t j) {
        std::vector<std::string>& warnings = notes[j];
        const TriangleMesh& mesh = drops[j];
        const std::string label
            = "droplet " + std::to_string(j) + (mesh.name.empty() ? "" : " '" + mesh.name + "'");
        if (mesh.positions.empty() || mesh.triangles.empty()) {
            warnings.push_back(label + " is empty; skipped");
            return;
        }
        bool ok = true;
        for (const auto& p : mesh.positions)
            ok = ok && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
        for (const auto& t : mesh.triangles)
            for (int c = 0; c < 3; ++c)
                ok = ok && t[c] >= 0 && size_t(t[c]) < mesh.positions.size();
        if (!ok) {
            warnings.push_back(
                label + " has non-finite positions or out-of-range indices; skipped");
            return;
        }
        std::string why;
        if (!is_watertight(mesh, &why))
            warnings.push_back(
                label + " is not closed (" + why + "); refraction through it is approximate");
        TriangleMesh with_normals;
        const TriangleMesh* src = &mesh;
        bool normals_ok = mesh.normals.size() == mesh.positions.size();
        for (size_t i = 0; normals_ok && i < mesh.normals.size(); ++i)
            normals_ok = std::isfinite(mesh.normals[i].x) && mesh.normals[i].length() > 0.5f;
        if (!normals_ok) {
            with_normals = mesh;
            compute_vertex_normals(with_normals);
            src = &with_normals;
        }
        DropletGeometry g;
        g.source_index = int(j);
        g.name = mesh.name;
        g.vertex_count = src->positions.size();
        g.positions.assign(3 * (g.vertex_count + 1), 0.0f);
        g.normals.assign(3 * (g.vertex_count + 1), 0.0f);
        g.box_min = V3f(k_inf);
        g.box_max = V3f(-k_inf);
        for (size_t i = 0; i < g.vertex_count; ++i) {
            const V3f p = src->positions[i];
            const V3f nn = src->normals[i].normalized();
            for (int c = 0; c < 3; ++c) {
                g.positions[3 * i + c] = p[c];
                g.normals[3 * i + c] = nn[c];
                g.box_min[c] = std::min(g.box_min[c], p[c]);
                g.box_max[c] = std::max(g.box_max[c], p[c]);
            }
        }
        std::vector<uint8_t> contact(g.vertex_count, 0);
        for (int v : src->contact_vertices)
            if (v >= 0 && size_t(v) < g.vertex_count)
                contact[size_t(v)] = 1;
        const bool has_contact = !src->contact_vertices.empty();
        g.indices.reserve(3 * src->triangles.size());
        g.is_base.reserve(src->triangles.size());
        for (const auto& t : src->triangles) {
            g.indices.insert(g.indices.end(), { uint32_t(t.x), uint32_t(t.y), uint32_t(t.z) });
            g.is_base.push_back(
                contact[size_t(t.x)] && contact[size_t(t.y)] && contact[size_t(t.z)]);
        }
        // Where is it on screen (kept for the proxy region and the footprint),
        // and what lies under it?
        double &x0 = g.screen_x0, &y0 = g.screen_y0, &x1 = g.screen_x1, &y1 = g.screen_y1;
        bool& behind = g.behind;
        int on_proxy = 0, tested = 0;
        for (size_t i = 0; i < g.vertex_count; ++i) {
            double sx, sy;
            const V3f p = src->positions[i];
            if (!m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy)) {
                behind = true;
                continue;
            }
            x0 = std::min(x0, sx), y0 = std::min(y0, sy), x1 = std::max(x1, sx),
            y1 = std::max(y1, sy);
            if (has_contact && !contact[i])
                continue;
            if (has_contact)
                g.base_x0 = std::min(g.base_x0, sx), g.base_y0 = std::min(g.base_y0, sy),
                g.base_x1 = std::max(g.base_x1, sx), g.base_y1 = std::max(g.base_y1, sy);
            ++tested;
            const int ix = int(std::floor(sx)), iy = int(std::floor(sy));
            if (ix >= 0 && iy >= 0 && ix < m_width && iy < m_height
                && m_pix_a[size_t(iy) * m_width + ix] > 0.0f)
                ++on_proxy;
        }
        if (behind)
            warnings.push_back(label + " reaches behind the camera");
        if (x1 < 0 || y1 < 0 || x0 > m_width || y0 > m_height)
            warnings.push_back(
                label + " lies outside the image; only its shadow and caustic can show");
        else if (tested > 0 && on_proxy == 0)
            warnings.push_back(label
                + " is off the proxy (no proxy surface under its contact line); "
                  "it is rendered floating, with no shadow on the photo");
        built[j] = std::move(g);
        usable[j] = 1;
    });
    for (size_t j = 0; j < drops.size(); ++j) {
        warnings.insert(warnings.end(), notes[j].begin(), notes[j].end());
        if (usable[j])
            m_droplets.push_back(std::move(built[j]));
    }
    return true;
}

void
Renderer::commit_scenes()
{
    // Two scenes of geometry (the proxy, the droplets) and a top-level scene
    // that instances both with identity transforms, so that the proxy's BVH
    // (4 M triangles at 1080p) is built once. A hit in the top-level scene
    // reports the geometry id inside its instanced scene: k_proxy_geom or 1 + j.
    m_proxy_scene = std::make_unique<rt::Scene>(m_device);
    m_drops_scene = std::make_unique<rt::Scene>(m_device);
    m_all_scene = std::make_unique<rt::Scene>(m_device);
    if (!m_proxy_indices.empty())
        m_proxy_scene->add_triangles(k_proxy_geom, m_proxy_positions,
            m_proxy_positions.size() / 3 - 1, m_proxy_indices, RTC_BUILD_QUALITY_MEDIUM);
    for (size_t j = 0; j < m_droplets.size(); ++j) {
        const DropletGeometry& d = m_droplets[j];
        m_drops_scene->add_triangles(unsigned(1 + j), d.positions, d.vertex_count, d.indices);
    }
    m_drops_scene->commit();
    m_proxy_scene->commit();
    m_all_scene->add_instance(*m_proxy_scene);
    m_all_scene->add_instance(*m_drops_scene);
    m_all_scene->commit();
    m_scene_proxy = m_proxy_scene->get();
    m_scene_drops = m_drops_scene->get();
    m_scene_all = m_all_scene->get();
}

void
Renderer::mark_wet_pixels()
{
    const size_t n = size_t(m_width) * m_height;
    m_pix_wet.assign(n, 0);
    std::vector<uint8_t> candidate(n, 0);
    for (const DropletGeometry& d : m_droplets) {
        if (d.behind) {
            std::fill(candidate.begin(), candidate.end(), 1);
            break;
        }
        if (d.base_x1 < d.base_x0)
            continue; // no base (a hanging droplet, or one off the proxy)
        const int x0 = std::max(0, int(std::floor(d.base_x0)) - 1),
                  x1 = std::min(m_width - 1, int(std::ceil(d.base_x1)) + 1),
                  y0 = std::max(0, int(std::floor(d.base_y0)) - 1),
                  y1 = std::min(m_height - 1, int(std::ceil(d.base_y1)) + 1);
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x)
                candidate[size_t(y) * m_width + x] = 1;
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            if (!candidate[i] || m_pix_a[i] <= 0.0f)
                continue;
            const V3f nn = m_pix_n[i];
            V3f o = offset_ray_origin(m_pix_p[i], nn);
            for (int guard = 0; guard < 4; ++guard) {
                const Hit h = intersect(m_scene_drops, o, nn);
                if (!h.valid)
                    break;
                V3f p, ng, ns;
                surface(h, p, ng, ns);
                const bool entering = nn.dot(ng) < 0.0f;
                if (entering && m_droplets[h.geom - 1].is_base[h.prim]) {
                    o = offset_ray_origin(p, -ng); // the base from below: look on
                    continue;
                }
                m_pix_wet[i] = !entering;
                break;
            }
        }
    });
}

void
Renderer::check_overlaps(std::vector<std::string>& warnings)
{
    // Candidate pairs by box overlap (sorted sweep on x), then a parity test of
    // a few vertices of one droplet against the other.
    std::vector<size_t> order(m_droplets.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
        [&](size_t a, size_t b) { return m_droplets[a].box_min.x < m_droplets[b].box_min.x; });
    size_t reported = 0, pairs = 0;
    for (size_t ia = 0; ia < order.size(); ++ia) {
        const DropletGeometry& A = m_droplets[order[ia]];
        for (size_t ib = ia + 1; ib < order.size(); ++ib) {
            const DropletGeometry& B = m_droplets[order[ib]];
            if (B.box_min.x > A.box_max.x)
                break;
            bool boxes = true;
            for (int c = 1; c < 3; ++c)
                boxes = boxes && A.box_min[c] <= B.box_max[c] && B.box_min[c] <= A.box_max[c];
            if (!boxes)
                continue;
            // Is some vertex of A strictly inside B (odd crossings along +Y')?
            const unsigned geom_b = unsigned(1 + order[ib]);
            bool inside = false;
            const size_t step = std::max<size_t>(1, A.vertex_count / 64);
            for (size_t i = 0; i < A.vertex_count && !inside; i += step) {
                V3f org(A.positions[3 * i], A.positions[3 * i + 1], A.positions[3 * i + 2]);
                if (org.x < B.box_min.x || org.x > B.box_max.x || org.y < B.box_min.y
                    || org.y > B.box_max.y || org.z < B.box_min.z || org.z > B.box_max.z)
                    continue;
                const V3f dir = V3f(0.267f, 0.873f, 0.408f).normalized();
                int crossings = 0;
                V3f o = org;
                for (int guard = 0; guard < 64; ++guard) {
                    const Hit h = rt::intersect(m_scene_drops, o, dir);
                    if (!h.valid)
                        break;
                    if (h.geom == geom_b)
                        ++crossings;
                    o += (h.t * 1.0001f + 1e-7f) * dir;
                }
                inside = (crossings % 2) == 1;
            }
            if (inside) {
                ++pairs;
                if (reported++ < 5)
                    warnings.push_back("droplets " + std::to_string(A.source_index) + " and "
                        + std::to_string(B.source_index)
                        + " overlap; they are rendered as one body of water (their union)");
            }
        }
    }
    if (pairs > 5)
        warnings.push_back(std::to_string(pairs) + " overlapping droplet pairs in all");
}

// The solve's sky visibility V and interreflected irradiance R per pixel
// (sky.V, bounce.R/G/B of the SOLVE layout, when the solve traced them): the
// texture then reproduces the photo with E_sky = π·V·L_env + R, and so does
// I_naug. Without them V = 1, R = 0 (the sky of dfx:Cmodel).
bool
Renderer::read_sky_visibility(const ImageBuf& solve, std::string* error)
{
    const ImageSpec& ss = solve.spec();
    std::vector<int> channels;
    for (int k : { k_solve_sky_visibility, k_solve_bounce_r, k_solve_bounce_g, k_solve_bounce_b })
        channels.push_back(find_channel(ss, k_solve_layout.channels[size_t(k)]));
    m_pix_sky_v.clear();
    m_pix_bounce.clear();
    if (channels[0] < 0)
        return true;
    std::vector<float> v;
    if (!read_channels(solve, channels, v)) {
        if (error)
            *error = "solve: cannot read sky.V / bounce.*";
        return false;
    }
    const size_t n = size_t(m_width) * m_height;
    m_pix_sky_v.resize(n);
    m_pix_bounce.resize(n);
    for (size_t i = 0; i < n; ++i) {
        const float* q = &v[4 * i];
        m_pix_sky_v[i] = std::isfinite(q[0]) ? std::clamp(q[0], 0.0f, 1.0f) : 1.0f;
        const V3f b(q[1], q[2], q[3]);
        m_pix_bounce[i] = finite3(b)
            ? V3f(std::max(0.0f, b.x), std::max(0.0f, b.y), std::max(0.0f, b.z))
            : V3f(0);
    }
    return true;
}

// The thin lens (docs/design.md §1 "Depth of field"): explicit parameters, then
// the proxy's DofEstimate metadata, then the photo's EXIF; a pinhole when no
// aperture is known. An aperture without a focus distance is an error.
bool
Renderer::setup_lens(const ImageSpec& photo, const ImageSpec& proxy,
    std::vector<std::string>& warnings, std::string* error)
{
    m_lens = ThinLens {};
    if (!m_settings.dof)
        return true;
    auto meta = [&](const char* name) {
        for (const ImageSpec* sp : { &proxy, &photo })
            if (const OIIO::ParamValue* p = sp->find_attribute(name))
                if (p->type().basetype == OIIO::TypeDesc::FLOAT
                    || p->type().basetype == OIIO::TypeDesc::DOUBLE)
                    return double(sp->get_float_attribute(name, 0.0f));
        return 0.0;
    };
    double focus = m_settings.focus ? double(*m_settings.focus) : meta("dfx:focus_distance");
    double aperture = 0;
    std::string source;
    if (m_settings.aperture) {
        aperture = *m_settings.aperture;
        source = "aperture=";
    }
    const double exif_fnumber = photo.get_float_attribute("FNumber", 0.0f);
    double fstop = m_settings.fstop ? double(*m_settings.fstop) : 0.0;
    if (!m_settings.aperture && !m_settings.fstop && meta("dfx:lens_aperture") > 0) {
        aperture = meta("dfx:lens_aperture");
        source = "the proxy's dfx:lens_aperture";
    } else if (!m_settings.aperture && !m_settings.fstop && m_settings.focus && exif_fnumber > 0) {
        fstop = exif_fnumber; // EXIF only when the user gave the focus distance
        source = "EXIF FNumber";
    }
    if (aperture == 0 && fstop > 0) {
        double focal_mm = m_settings.focal_length ? double(*m_settings.focal_length)
                                                  : photo.get_float_attribute("FocalLength", 0.0f);
        if (!(focal_mm > 0))
            focal_mm = 18.0 / std::tan(0.5 * m_camera.hfov_radians); // 35 mm equivalent
        aperture = focal_mm / 1000.0 / (2.0 * fstop);
        if (source.empty())
            source = "fstop=";
    }
    if (!std::isfinite(aperture) || aperture < 0 || !std::isfinite(focus) || focus < 0) {
        if (error)
            *error = "lens: aperture and focus must be finite and non-negative";
        return false;
    }
    if (aperture > 0 && !(focus > 0)) {
        if (error)
            *error = "lens: an aperture (from " + source
                + ") but no focus distance: give focus= (metres along the view axis) or run "
                  "--dofestimate on the proxy, or dof=0";
        return false;
    }
    if (aperture == 0 && m_settings.focus)
        warnings.push_back("focus= without an aperture (aperture=, fstop=, dfx:lens_aperture or "
                           "EXIF FNumber): rendered with a pinhole");
    m_lens.aperture = aperture;
    m_lens.focus = aperture > 0 ? focus : 0.0;
    return true;
}

} // namespace dfx::render
