// SPDX-License-Identifier: Apache-2.0
#include "proxy_geometry.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imagebufalgo_util.h>

#include <dfx/constants.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>

using Imath::V3d;
using OIIO::ImageBuf;
using OIIO::ROI;

namespace dfx {

namespace {

constexpr int k_spindle_steps = 64; // marching samples along the ray's chord
constexpr int k_refine_iterations = 48; // golden-section / bisection steps

// ---------------------------------------------------------------------------
// Shape pieces shared by the intersection and the silhouette function
// ---------------------------------------------------------------------------

struct Axis {
    V3d start, dir;
    double length;
};

Axis
shape_axis(const ProxyShape& s)
{
    const V3d d = s.axis_end - s.point;
    return { s.point, d / d.length(), d.length() };
}

// Spindle radius profile r(u) = R·sin(πu)^k on [0,1], continued to a negative
// value outside (sign(sin)·|sin|^k on [−½, 3/2], −R beyond) so that
// ρ − r(u) is continuous everywhere and positive off the spindle.
double
spindle_profile(const ProxyShape& s, double u)
{
    const double uc = std::clamp(u, -0.5, 1.5);
    const double sn = std::sin(k_pi * uc);
    if (s.exponent == 1.0)
        return s.radius * sn;
    return s.radius * std::copysign(std::pow(std::abs(sn), s.exponent), sn);
}

// g(t) = ρ(t) − r(u(t)) along one ray, and its derivative, in closed form:
// ρ(t)² = q2·t² + q1·t + q0 (the squared distance of t·dir from the axis line) and
// u(t) = (t·(dir·a) − A·a)/L, linear in t.
struct SpindleRay {
    double q2, q1, q0, du_dt, u0, radius, exponent;

    double u_at(double t) const { return u0 + du_dt * t; }
    double rho(double t) const { return std::sqrt(std::max(q2 * t * t + q1 * t + q0, 0.0)); }
    double profile(double u) const
    {
        const double uc = std::clamp(u, -0.5, 1.5);
        const double sn = std::sin(k_pi * uc);
        if (exponent == 1.0)
            return radius * sn;
        return radius * std::copysign(std::pow(std::abs(sn), exponent), sn);
    }
    double g(double t) const { return rho(t) - profile(u_at(t)); }
    // g and dg/dt. r'(u) = R·k·π·sin^(k−1)(πu)·cos(πu) (infinite at the tips for k < 1:
    // capped, which only slows Newton there).
    void g_and_slope(double t, double& value, double& slope) const
    {
        const double rho2 = std::max(q2 * t * t + q1 * t + q0, 0.0), rh = std::sqrt(rho2);
        const double u = std::clamp(u_at(t), 0.0, 1.0);
        const double sn = std::sin(k_pi * u), cs = std::cos(k_pi * u);
        double r, dr;
        if (exponent == 1.0) {
            r = radius * sn;
            dr = radius * k_pi * cs;
        } else {
            const double p = sn > 0 ? std::pow(sn, exponent - 1.0) : (exponent > 1 ? 0.0 : 1e300);
            r = radius * p * sn;
            dr = std::clamp(radius * exponent * k_pi * p * cs, -1e300, 1e300);
        }
        value = rh - r;
        const double drho = rh > 1e-300 ? (2.0 * q2 * t + q1) / (2.0 * rh) : 0.0;
        slope = drho - dr * du_dt;
    }
};

// On a piece of the chord where the profile is concave (all of [0,1] for k ≤ 1;
// tan²(πu) ≥ k − 1 for k > 1), g is convex in t (ρ is convex, −r(u(t)) is convex).
//
// First root: Newton from the left end. For a convex g the tangent lies below the
// curve, so from a point with g > 0 the tangent's zero never passes the first
// root (no root is skipped), the iterates increase monotonically, and a point with
// g > 0 and g' ≥ 0, or a tangent zero past the piece's end, proves there is no
// root. Quadratic convergence for all but grazing rays (capped, then bisection on
// the sign of g' as below).
//
// `hint` (a neighbouring ray's root) may start it later: a point with g > 0 and
// g' < 0 certifies that no root lies before it (the convex g is above its
// tangent there, which is positive to the left), so Newton starts there.
enum class RootSearch { Hit, Miss, Undecided };

RootSearch
convex_first_root(
    const SpindleRay& ray, double a, double b, double hint, double& t_root, double& g_last)
{
    double t = a, g, slope;
    if (hint > a && hint < b) {
        ray.g_and_slope(hint, g, slope);
        if (g > 0.0 && slope < 0.0)
            t = hint;
    }
    if (t == a)
        ray.g_and_slope(t, g, slope);
    g_last = g;
    if (g <= 0.0) {
        t_root = t;
        return RootSearch::Hit;
    }
    // Stop when a step is below 1e-11 of the distance: far below the float output.
    const double tolerance = 1e-11 * std::abs(b);
    for (int it = 0; it < 60; ++it) {
        if (!(slope < 0.0))
            return RootSearch::Miss; // g increasing from a positive value: no root ahead
        const double next = t - g / slope;
        if (next > b)
            return RootSearch::Miss; // the tangent stays positive over the piece: so does g
        if (next - t <= tolerance) {
            t_root = next;
            return RootSearch::Hit;
        }
        t = next;
        ray.g_and_slope(t, g, slope);
        g_last = g;
        if (g <= 0.0) { // only by rounding (the tangent is below g): t is the root
            t_root = t;
            return RootSearch::Hit;
        }
    }
    return RootSearch::Undecided; // slow (grazing): the caller decides by the minimum
}

// Minimum of the convex g over [a, b] (the silhouette function of the piece): the
// zero of the increasing g' by regula falsi with the Illinois modification (a
// bracket is kept, superlinear), bisection when the bracket shrinks slowly.
double
convex_minimum(const SpindleRay& ray, double a, double b, double* t_min = nullptr)
{
    double ga, sa, gb, sb;
    ray.g_and_slope(a, ga, sa);
    ray.g_and_slope(b, gb, sb);
    auto done = [&](double t, double v) {
        if (t_min)
            *t_min = t;
        return v;
    };
    if (sa >= 0.0)
        return done(a, ga);
    if (sb <= 0.0)
        return done(b, gb);
    double best = std::min(ga, gb), t_best = ga < gb ? a : b;
    int side = 0;
    const double tolerance = 1e-13 * std::max(1.0, std::abs(b));
    for (int it = 0; it < 100 && b - a > tolerance; ++it) {
        const double width = b - a;
        double t = a - sa * (b - a) / (sb - sa);
        if (!(t > a && t < b))
            t = 0.5 * (a + b);
        double g, slope;
        ray.g_and_slope(t, g, slope);
        if (g < best)
            best = g, t_best = t;
        if (slope < 0.0) {
            a = t, sa = slope;
            if (side == -1)
                sb *= 0.5;
            side = -1;
        } else {
            b = t, sb = slope;
            if (side == 1)
                sa *= 0.5;
            side = 1;
        }
        if (b - a > 0.5 * width && it % 2 == 1) { // slow: one bisection step
            const double m = 0.5 * (a + b);
            ray.g_and_slope(m, g, slope);
            if (g < best)
                best = g, t_best = m;
            (slope < 0.0 ? a : b) = m;
            (slope < 0.0 ? sa : sb) = slope;
            side = 0;
        }
    }
    return done(t_best, best);
}

// A piece where the profile is convex (the needle tips of k > 1): g is a difference
// of convex functions, so it is marched (k_spindle_steps samples, then bisection of
// the first sign change, or golden section around the smallest sample).
double
marched_piece(const SpindleRay& ray, double t_lo, double t_hi, double* t_root)
{
    const double step = (t_hi - t_lo) / k_spindle_steps;
    auto g = [&](double t) { return ray.g(t); };
    auto root_between = [&](double a, double b) { // g(a) > 0 >= g(b)
        for (int it = 0; it < k_refine_iterations; ++it) {
            const double m = 0.5 * (a + b);
            (g(m) > 0.0 ? a : b) = m;
        }
        return b;
    };
    double best = g(t_lo);
    int best_index = 0;
    if (best < 0.0 && t_root) {
        *t_root = t_lo;
        return best;
    }
    for (int i = 1; i <= k_spindle_steps; ++i) {
        const double v = g(t_lo + i * step);
        if (v < 0.0 && t_root) { // first negative sample: the first root is before it
            *t_root = root_between(t_lo + (i - 1) * step, t_lo + i * step);
            return v;
        }
        if (v < best) {
            best = v;
            best_index = i;
        }
    }
    double a = t_lo + std::max(best_index - 1, 0) * step;
    double b = t_lo + std::min(best_index + 1, k_spindle_steps) * step;
    const double r = 0.5 * (std::sqrt(5.0) - 1.0);
    double x1 = b - r * (b - a), x2 = a + r * (b - a), f1 = g(x1), f2 = g(x2);
    for (int it = 0; it < k_refine_iterations; ++it) {
        if (f1 < f2) {
            b = x2, x2 = x1, f2 = f1, x1 = b - r * (b - a), f1 = g(x1);
        } else {
            a = x1, x1 = x2, f1 = f2, x2 = a + r * (b - a), f2 = g(x2);
        }
    }
    const double t_min = f1 < f2 ? x1 : x2;
    best = std::min(best, std::min(f1, f2));
    if (best < 0.0 && t_root)
        *t_root = root_between(t_lo + std::max(best_index - 1, 0) * step, t_min);
    return best;
}

// The spindle along the ray's chord [t_lo, t_hi] (inside the radius-R cylinder and
// the end slab). With `t_root`: a negative value and the first root when the ray
// hits (with !root_needed, some point inside), else a positive value. Without: the
// minimum of g over the chord (negative exactly when the ray hits), the continuous
// silhouette function.
double
spindle_chord(const ProxyShape& s, const Axis& ax, const V3d& dir, double t_lo, double t_hi,
    double* t_root, double t_hint, bool root_needed)
{
    const V3d w = -ax.start;
    const V3d dp = dir - dir.dot(ax.dir) * ax.dir, wp = w - w.dot(ax.dir) * ax.dir;
    SpindleRay ray;
    ray.q2 = dp.dot(dp), ray.q1 = 2.0 * dp.dot(wp), ray.q0 = wp.dot(wp);
    ray.du_dt = dir.dot(ax.dir) / ax.length;
    ray.u0 = -ax.start.dot(ax.dir) / ax.length;
    ray.radius = s.radius, ray.exponent = s.exponent;

    // Split the chord where the profile changes from convex to concave (k > 1):
    // u_c = atan(√(k−1))/π and 1 − u_c. Pieces in the order of t.
    // The silhouette function's chord also reaches past the tips (u < 0, u > 1):
    // cut there too. Pieces in the order of t.
    double cuts[4];
    int ncuts = 0;
    if (std::abs(ray.du_dt) > 0) {
        double us[4];
        int nu = 0;
        us[nu++] = 0.0, us[nu++] = 1.0;
        if (s.exponent > 1.0) {
            const double uc = std::atan(std::sqrt(s.exponent - 1.0)) / k_pi;
            us[nu++] = uc, us[nu++] = 1.0 - uc;
        }
        for (int i = 0; i < nu; ++i) {
            const double t = (us[i] - ray.u0) / ray.du_dt;
            if (t > t_lo && t < t_hi)
                cuts[ncuts++] = t;
        }
        for (int i = 1; i < ncuts; ++i) // insertion sort of ≤ 4 values
            for (int j = i; j > 0 && cuts[j] < cuts[j - 1]; --j)
                std::swap(cuts[j], cuts[j - 1]);
    }
    double bounds[6] = { t_lo, 0, 0, 0, 0, 0 };
    for (int i = 0; i < ncuts; ++i)
        bounds[1 + i] = cuts[i];
    bounds[1 + ncuts] = t_hi;
    auto concave = [&](double a, double b) {
        const double u = ray.u_at(0.5 * (a + b)); // a piece lies on one side of the cuts
        if (u < 0.0 || u > 1.0)
            return false; // past a tip: the negative continuation of r is not concave
        if (s.exponent <= 1.0)
            return true;
        const double tn = std::tan(k_pi * u);
        return tn * tn >= s.exponent - 1.0 || !std::isfinite(tn);
    };
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= ncuts; ++i) {
        const double a = bounds[i], b = bounds[i + 1];
        if (!(b > a))
            continue;
        if (concave(a, b)) {
            if (t_root && !root_needed) {
                // Hit or miss only: most rays that hit pass inside the spindle where
                // they come closest to its axis, t* = −q1/(2 q2): one evaluation.
                const double t_axis
                    = ray.q2 > 0 ? std::clamp(-ray.q1 / (2.0 * ray.q2), a, b) : 0.5 * (a + b);
                if (ray.g(t_axis) < 0.0) {
                    *t_root = t_axis; // a point inside, not the first root
                    return -1.0;
                }
            }
            if (t_root) {
                double t, g_last;
                const RootSearch found = convex_first_root(ray, a, b, t_hint, t, g_last);
                if (found == RootSearch::Hit) {
                    *t_root = t;
                    return -1.0; // any negative value: a hit
                }
                if (found == RootSearch::Miss) { // certified: g > 0 on [a, b]
                    best = std::min(best, g_last);
                    continue;
                }
            }
            double t_min;
            const double v = convex_minimum(ray, a, b, &t_min);
            if (v < 0.0 && t_root) { // grazing root Newton gave up on: bisect to it
                double lo = a, hi = t_min;
                for (int it = 0; it < k_refine_iterations; ++it) {
                    const double m = 0.5 * (lo + hi);
                    (ray.g(m) > 0.0 ? lo : hi) = m;
                }
                *t_root = hi;
                return v;
            }
            best = std::min(best, v);
        } else {
            const double v = marched_piece(ray, a, b, t_root);
            if (v < 0.0 && t_root)
                return v;
            best = std::min(best, v);
        }
    }
    return best;
}

// The spindle's implicit function ρ − r(u) along one ray: the chord through the
// radius-R cylinder and the end slab (closed form), early misses, then
// spindle_chord(). Returns the minimum of ρ − r(u) along the chord (positive when
// the ray misses); when `t_root` is given and the ray hits, a negative value and
// the first root along the ray.
double
spindle_march(const ProxyShape& s, const V3d& dir, double* t_root, double t_hint = -1.0,
    bool root_needed = true)
{
    const Axis ax = shape_axis(s);
    // The spindle lies inside the cylinder of radius R around its axis and
    // between the planes u = 0 and u = 1: only the ray's chord through that region
    // is searched for a root; a ray farther than R from the axis line misses.
    //
    // As the silhouette function (no t_root) the value must be continuous where it
    // crosses 0, because coverage interpolates it linearly on a sub-grid: the
    // shortcuts below return lower bounds of min ρ − r, not the minimum, so they are
    // taken only when that bound exceeds R/4 (then the whole sub-square is positive),
    // and the chord is searched in the wider region ρ ≤ 5R/4, −½ ≤ u ≤ 3/2 where
    // r(u) is continued negatively past the tips (ρ − r > R/4 outside it).
    const bool silhouette = t_root == nullptr;
    const double margin = silhouette ? 0.25 * s.radius : 0.0;
    const double radius = s.radius + margin;
    const double u_begin = silhouette ? -0.5 : 0.0, u_end = silhouette ? 1.5 : 1.0;
    double t_lo, t_hi;
    const V3d cross = dir.cross(ax.dir);
    const double sin_angle = cross.length();
    if (sin_angle > 1e-12) {
        const double dist = std::abs(ax.start.dot(cross)) / sin_angle;
        if (dist >= radius)
            return dist - s.radius;
        const V3d w = -ax.start;
        const V3d dp = dir - dir.dot(ax.dir) * ax.dir, wp = w - w.dot(ax.dir) * ax.dir;
        const double qa = dp.dot(dp), qb = 2.0 * dp.dot(wp), qc = wp.dot(wp) - radius * radius;
        const double root = std::sqrt(std::max(qb * qb - 4.0 * qa * qc, 0.0));
        t_lo = (-qb - root) / (2.0 * qa), t_hi = (-qb + root) / (2.0 * qa);
    } else { // looking along the axis: the bounding sphere's chord
        const V3d middle = ax.start + 0.5 * ax.length * ax.dir;
        const double half_length = 0.5 * (u_end - u_begin) * ax.length;
        const double bound = std::sqrt(half_length * half_length + radius * radius);
        const double t_mid = dir.dot(middle), miss = (middle - t_mid * dir).length();
        if (miss >= bound)
            return miss - bound + margin;
        const double half = std::sqrt(bound * bound - miss * miss);
        t_lo = t_mid - half, t_hi = t_mid + half;
    }
    // Clip to the slab u_begin ≤ u ≤ u_end, u(t) = (t·(dir·a) − A·a)/L.
    const double da = dir.dot(ax.dir), aa = ax.start.dot(ax.dir);
    if (std::abs(da) > 1e-15) {
        const double ta = (u_begin * ax.length + aa) / da, tb = (u_end * ax.length + aa) / da;
        t_lo = std::max(t_lo, std::min(ta, tb));
        t_hi = std::min(t_hi, std::max(ta, tb));
    } else if (-aa < u_begin * ax.length || -aa > u_end * ax.length) {
        return s.radius; // parallel to the end planes, outside them
    }
    t_lo = std::max(t_lo, 0.0);
    if (!(t_hi > t_lo))
        return s.radius; // the chord misses the slab: a miss
    if (sin_angle > 1e-12) {
        // The profile is monotone on each side of u = ½: its largest value over
        // the chord's u-range bounds r, so a ray farther than that from the axis
        // misses (ρ − r ≥ distance − r_max > 0) without a search.
        const double dist = std::abs(ax.start.dot(cross)) / sin_angle;
        const double ua = (t_lo * da - aa) / ax.length, ub = (t_hi * da - aa) / ax.length;
        const double u_min = std::min(ua, ub), u_max = std::max(ua, ub);
        const double r_max = (u_min <= 0.5 && u_max >= 0.5)
            ? s.radius
            : spindle_profile(s, u_max < 0.5 ? u_max : u_min); // the end nearer ½
        if (dist - r_max > margin)
            return dist - r_max;
    }
    return spindle_chord(s, ax, dir, t_lo, t_hi, t_root, t_hint, root_needed);
}

} // namespace

// ---------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------

std::string
ProxyShape::describe() const
{
    std::ostringstream out;
    out.precision(6);
    auto v = [&](const V3d& p) { out << "(" << p.x << "," << p.y << "," << p.z << ")"; };
    switch (kind) {
    case Kind::Plane:
        out << "plane point=";
        v(point);
        out << " normal=";
        v(normal);
        break;
    case Kind::Sphere:
        out << "sphere centre=";
        v(point);
        out << " radius=" << radius;
        break;
    case Kind::Cylinder:
    case Kind::Spindle:
        out << (kind == Kind::Cylinder ? "cylinder" : "spindle") << " axis=";
        v(point);
        out << "-";
        v(axis_end);
        out << " radius=" << radius;
        if (kind == Kind::Spindle)
            out << " profile=R*sin(pi*u)^" << exponent;
        break;
    }
    out << " (world metres, camera at the origin)";
    return out.str();
}

bool
intersect_proxy(const ProxyShape& s, const V3d& dir, ProxyHit& hit)
{
    switch (s.kind) {
    case ProxyShape::Kind::Plane: {
        const double facing = s.normal.dot(dir);
        if (!(facing < 0.0))
            return false;
        hit.t = s.normal.dot(s.point) / facing; // n·p0 < 0 (camera on the normal's side)
        hit.position = hit.t * dir;
        hit.normal = s.normal;
        return hit.t > 0.0;
    }
    case ProxyShape::Kind::Sphere: {
        const double t_mid = dir.dot(s.point);
        const double miss2 = (s.point - t_mid * dir).length2();
        if (!(miss2 < s.radius * s.radius))
            return false;
        hit.t = t_mid - std::sqrt(s.radius * s.radius - miss2);
        if (!(hit.t > 0.0))
            return false;
        hit.position = hit.t * dir;
        hit.normal = (hit.position - s.point) / s.radius;
        return true;
    }
    case ProxyShape::Kind::Cylinder: {
        const Axis ax = shape_axis(s);
        const V3d w = -ax.start; // ray origin (0) minus axis start
        const V3d dp = dir - dir.dot(ax.dir) * ax.dir, wp = w - w.dot(ax.dir) * ax.dir;
        const double qa = dp.dot(dp), qb = 2.0 * dp.dot(wp), qc = wp.dot(wp) - s.radius * s.radius;
        const double disc = qb * qb - 4.0 * qa * qc;
        if (!(qa > 1e-300) || !(disc > 0.0))
            return false;
        hit.t = (-qb - std::sqrt(disc)) / (2.0 * qa); // the entering root only
        if (!(hit.t > 0.0))
            return false;
        hit.position = hit.t * dir;
        const double along = (hit.position - ax.start).dot(ax.dir);
        if (!(along > 0.0 && along < ax.length))
            return false;
        hit.normal = (hit.position - ax.start - along * ax.dir) / s.radius;
        hit.normal.normalize();
        return true;
    }
    case ProxyShape::Kind::Spindle: {
        double t = 0;
        if (!(spindle_march(s, dir, &t) < 0.0))
            return false;
        hit.t = t;
        hit.position = t * dir;
        hit.normal = proxy_normal_at(s, hit.position);
        return true;
    }
    }
    return false;
}

double
proxy_silhouette_function(const ProxyShape& s, const V3d& dir)
{
    switch (s.kind) {
    case ProxyShape::Kind::Plane:
        return s.normal.dot(dir); // < 0: the ray meets the front
    case ProxyShape::Kind::Sphere: {
        const double t_mid = dir.dot(s.point);
        return (s.point - t_mid * dir).length() - s.radius;
    }
    case ProxyShape::Kind::Cylinder: {
        // max(distance between the ray's line and the axis − R, distance past an end).
        const Axis ax = shape_axis(s);
        const V3d cross = dir.cross(ax.dir);
        const double sin_angle = cross.length();
        if (sin_angle < 1e-12)
            return 1.0; // looking along the axis: the open ends show nothing
        const double side = std::abs(ax.start.dot(cross)) / sin_angle - s.radius;
        double along;
        if (side < 0.0) {
            // Inside the infinite cylinder's silhouette: the axial position of
            // the entering root, the point intersect_proxy() would return.
            const V3d w = -ax.start;
            const V3d dp = dir - dir.dot(ax.dir) * ax.dir, wp = w - w.dot(ax.dir) * ax.dir;
            const double qa = dp.dot(dp), qb = 2.0 * dp.dot(wp),
                         qc = wp.dot(wp) - s.radius * s.radius;
            const double t_enter
                = (-qb - std::sqrt(std::max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa);
            along = (t_enter * dir - ax.start).dot(ax.dir);
        } else {
            // Closest point of the axis line to the ray's line (mutual
            // perpendicular); equals the entering root's at tangency.
            const double b = dir.dot(ax.dir), d = -dir.dot(ax.start), e = -ax.dir.dot(ax.start);
            along = (e - b * d) / (1.0 - b * b);
        }
        const double past_end = std::max(-along, along - ax.length);
        const double g = std::max(side, past_end);
        return g < 0.0 ? g : std::max(g, 0.0);
    }
    case ProxyShape::Kind::Spindle:
        return spindle_march(s, dir, nullptr);
    }
    return 1.0;
}

V3d
proxy_normal_at(const ProxyShape& s, const V3d& p)
{
    switch (s.kind) {
    case ProxyShape::Kind::Plane:
        return s.normal;
    case ProxyShape::Kind::Sphere:
        return (p - s.point).normalized();
    case ProxyShape::Kind::Cylinder: {
        const Axis ax = shape_axis(s);
        const V3d rel = p - ax.start;
        return (rel - rel.dot(ax.dir) * ax.dir).normalized();
    }
    case ProxyShape::Kind::Spindle: {
        // ∇(ρ − r(u)) = e_ρ − (r'(u)/L)·axis, r'(u) = R·k·π·sin^(k−1)(πu)·cos(πu).
        const Axis ax = shape_axis(s);
        const V3d rel = p - ax.start;
        const double along = rel.dot(ax.dir), u = along / ax.length;
        const V3d radial = rel - along * ax.dir;
        if (radial.length() < 1e-300)
            return u < 0.5 ? -ax.dir : ax.dir; // a tip
        const double sn = std::max(std::sin(k_pi * u), 1e-12);
        const double slope = s.radius * s.exponent * k_pi
            * (s.exponent == 1.0 ? 1.0 : std::pow(sn, s.exponent - 1.0)) * std::cos(k_pi * u);
        return (radial.normalized() - (slope / ax.length) * ax.dir).normalized();
    }
    }
    return V3d(0, 0, 1);
}

double
clipped_square_area(double g00, double g10, double g11, double g01)
{
    const double xs[4] = { 0, 1, 1, 0 }, ys[4] = { 0, 0, 1, 1 };
    const double gs[4] = { g00, g10, g11, g01 };
    if (g00 < 0 && g10 < 0 && g11 < 0 && g01 < 0)
        return 1.0;
    if (g00 >= 0 && g10 >= 0 && g11 >= 0 && g01 >= 0)
        return 0.0;
    // Sutherland–Hodgman against g < 0, then the shoelace formula.
    double px[8], py[8];
    int n = 0;
    for (int i = 0; i < 4; ++i) {
        const int j = (i + 1) % 4;
        const bool in_i = gs[i] < 0, in_j = gs[j] < 0;
        if (in_i) {
            px[n] = xs[i], py[n] = ys[i], ++n;
        }
        if (in_i != in_j) {
            const double f = gs[i] / (gs[i] - gs[j]);
            px[n] = xs[i] + f * (xs[j] - xs[i]), py[n] = ys[i] + f * (ys[j] - ys[i]), ++n;
        }
    }
    double area = 0;
    for (int i = 0; i < n; ++i) {
        const int j = (i + 1) % n;
        area += px[i] * py[j] - px[j] * py[i];
    }
    return std::clamp(0.5 * std::abs(area), 0.0, 1.0);
}

// ---------------------------------------------------------------------------
// Parameters → shape
// ---------------------------------------------------------------------------

const char*
proxy_shape_name(ProxyShape::Kind kind)
{
    switch (kind) {
    case ProxyShape::Kind::Plane:
        return "plane";
    case ProxyShape::Kind::Cylinder:
        return "cylinder";
    case ProxyShape::Kind::Spindle:
        return "spindle";
    case ProxyShape::Kind::Sphere:
        return "sphere";
    }
    return "?";
}

bool
proxy_shape_from_settings(
    const Camera& cam, const ProxySettings& settings, ProxyShape& shape, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    const std::string kind = proxy_shape_name(settings.shape);
    const double depth = settings.depth;
    const double radius_px = settings.radius;
    const double metres_per_pixel = depth / cam.focal_pixels;
    auto pixel_point = [&](const char* name, const std::optional<Imath::V2d>& v, bool required,
                           double& x, double& y) {
        // Placements are display-window pixels (the photo as it is shown).
        if (v) {
            x = cam.buffer_x(v->x), y = cam.buffer_y(v->y);
            return true;
        }
        if (required)
            return fail(std::string("shape=") + kind + " needs '" + name
                + "=x,y' (pixels), which is missing");
        // default: the centre of the display window
        x = cam.buffer_x(0.5 * cam.full_width), y = cam.buffer_y(0.5 * cam.full_height);
        return true;
    };
    if (settings.shape == ProxyShape::Kind::Plane) {
        double cx, cy;
        if (!pixel_point("center", settings.center, false, cx, cy))
            return false;
        const double tilt = settings.tilt * k_pi / 180.0;
        const double yaw = settings.yaw * k_pi / 180.0;
        // Camera space: facing the camera (+Z) at tilt = yaw = 0; tilt turns the
        // normal towards camera +Y (the top of the plane recedes), yaw towards +X.
        const V3d n_camera(
            std::sin(yaw) * std::cos(tilt), std::sin(tilt), std::cos(yaw) * std::cos(tilt));
        shape.kind = ProxyShape::Kind::Plane;
        shape.point = cam.point_at_depth(cx, cy, depth);
        shape.normal = apply(cam.world_from_camera, n_camera).normalized();
        if (!(shape.normal.dot(shape.point) < -1e-9 * depth))
            return fail("the plane passes through the camera (tilt/yaw too close to ±90°)");
        return true;
    }
    if (!(radius_px > 0.0))
        return fail("shape=" + kind + " needs 'radius=R' (pixels, > 0)");
    shape.radius = radius_px * metres_per_pixel;
    if (shape.radius >= depth)
        return fail("radius=" + std::to_string(radius_px) + " pixels is "
            + std::to_string(shape.radius) + " m at depth=" + std::to_string(depth)
            + " m: the shape would contain the camera; use a smaller radius or a larger depth");
    if (settings.shape == ProxyShape::Kind::Sphere) {
        double cx, cy;
        if (!pixel_point("center", settings.center, false, cx, cy))
            return false;
        shape.kind = ProxyShape::Kind::Sphere;
        shape.point = cam.point_at_depth(cx, cy, depth);
        return true;
    }
    double x0, y0, x1, y1;
    if (!pixel_point("p0", settings.p0, true, x0, y0)
        || !pixel_point("p1", settings.p1, true, x1, y1))
        return false;
    if (std::hypot(x1 - x0, y1 - y0) < 1e-6)
        return fail("p0 and p1 are the same point: the axis has no direction");
    shape.kind = settings.shape;
    shape.point = cam.point_at_depth(x0, y0, depth);
    const double depth1 = settings.depth1.value_or(depth);
    if (shape.radius >= depth1)
        return fail("radius=" + std::to_string(radius_px) + " pixels is "
            + std::to_string(shape.radius) + " m, not less than depth1=" + std::to_string(depth1)
            + " m: the shape would contain the camera; use a smaller radius or a larger depth1");
    shape.axis_end = cam.point_at_depth(x1, y1, depth1);
    shape.exponent = settings.exponent;
    return true;
}

// ---------------------------------------------------------------------------
// The image
// ---------------------------------------------------------------------------

namespace {

// intersect_proxy() for rays taken in scan order: the spindle's Newton search
// starts just before the previous ray's root when that point certifies it
// (convex_first_root), and `hit` = nullptr skips the normal.
struct ScanHint {
    double previous = -1.0, before = -1.0; ///< the last two roots of the scan (-1: none)
    double next() const
    {
        if (previous < 0.0)
            return -1.0;
        // Linear prediction, less half the last step and a relative 1e-6 margin, so
        // that it usually falls just before the root.
        const double delta = before < 0.0 ? 0.0 : previous - before;
        return previous + delta - (0.5 * std::abs(delta) + 1e-6 * previous);
    }
};

bool
intersect_in_scan(const ProxyShape& shape, const V3d& dir, ScanHint& scan, ProxyHit* hit)
{
    if (shape.kind != ProxyShape::Kind::Spindle) {
        ProxyHit local;
        return intersect_proxy(shape, dir, hit ? *hit : local);
    }
    double t = 0;
    if (!hit) // hit or miss only (the corner grid)
        return spindle_march(shape, dir, &t, -1.0, false) < 0.0;
    if (!(spindle_march(shape, dir, &t, scan.next()) < 0.0)) {
        scan = ScanHint();
        return false;
    }
    scan.before = scan.previous;
    scan.previous = t;
    if (hit) {
        hit->t = t;
        hit->position = t * dir;
        hit->normal = proxy_normal_at(shape, hit->position);
    }
    return true;
}

// One tile of the PROXY image. Pure: reads the camera and shape, writes its ROI.
void
proxy_geometry_impl(ImageBuf& dst, const Camera& cam, const ProxyShape& shape, int samples, ROI roi)
{
    const int w = roi.width(), h = roi.height();
    // Hit / miss at the pixel corners of the tile.
    std::vector<unsigned char> corner((w + 1) * (h + 1));
    for (int j = 0; j <= h; ++j) {
        ScanHint scan;
        for (int i = 0; i <= w; ++i)
            corner[j * (w + 1) + i] = intersect_in_scan(
                shape, cam.ray_direction(roi.xbegin + i, roi.ybegin + j), scan, nullptr);
    }
    std::vector<double> g((samples + 1) * (samples + 1));
    for (int j = 0; j < h; ++j) {
        const int y = roi.ybegin + j;
        float* row = static_cast<float*>(dst.pixeladdr(roi.xbegin, y));
        ScanHint scan;
        for (int i = 0; i < w; ++i) {
            const int x = roi.xbegin + i;
            float* px = row + 7 * i;
            ProxyHit hit;
            const bool centre
                = intersect_in_scan(shape, cam.ray_direction(x + 0.5, y + 0.5), scan, &hit);
            const int corners = corner[j * (w + 1) + i] + corner[j * (w + 1) + i + 1]
                + corner[(j + 1) * (w + 1) + i] + corner[(j + 1) * (w + 1) + i + 1];
            double coverage;
            if (corners == 4 && centre) {
                coverage = 1.0;
            } else if (corners == 0 && !centre) {
                coverage = 0.0;
            } else {
                // Silhouette pixel: the area where the silhouette function is
                // negative, linear on each of samples² sub-squares.
                const int n = samples;
                for (int b = 0; b <= n; ++b)
                    for (int a = 0; a <= n; ++a)
                        g[b * (n + 1) + a] = proxy_silhouette_function(
                            shape, cam.ray_direction(x + double(a) / n, y + double(b) / n));
                double area = 0;
                for (int b = 0; b < n; ++b)
                    for (int a = 0; a < n; ++a)
                        area += clipped_square_area(g[b * (n + 1) + a], g[b * (n + 1) + a + 1],
                            g[(b + 1) * (n + 1) + a + 1], g[(b + 1) * (n + 1) + a]);
                coverage = area / (double(n) * n);
                if (!centre && coverage > 0.0) {
                    // N, P from the hitting sub-grid point nearest the centre.
                    double best = 1e300;
                    for (int b = 0; b <= n; ++b)
                        for (int a = 0; a <= n; ++a) {
                            const double d2
                                = (a - 0.5 * n) * (a - 0.5 * n) + (b - 0.5 * n) * (b - 0.5 * n);
                            if (g[b * (n + 1) + a] >= 0.0 || d2 >= best)
                                continue;
                            ProxyHit sub;
                            if (intersect_proxy(shape,
                                    cam.ray_direction(x + double(a) / n, y + double(b) / n), sub)) {
                                best = d2;
                                hit = sub;
                            }
                        }
                    if (best == 1e300)
                        coverage = 0.0; // no sub-sample really hits: nothing to shade
                }
            }
            if (coverage > 0.0) {
                px[0] = float(hit.normal.x), px[1] = float(hit.normal.y),
                px[2] = float(hit.normal.z);
                px[3] = float(hit.position.x), px[4] = float(hit.position.y),
                px[5] = float(hit.position.z);
            } else {
                std::fill(px, px + 6, 0.0f);
            }
            px[6] = float(coverage);
        }
    }
}

} // namespace

bool
render_proxy(ImageBuf& dst, const Camera& cam, const ProxyShape& shape, int samples, ROI roi,
    int nthreads, const ProgressFn& progress)
{
    if (cam.width <= 0 || cam.height <= 0 || !(cam.focal_pixels > 0.0)) {
        dst.errorfmt("ProxyGeometry: invalid camera ({}x{}, focal {} px)", cam.width, cam.height,
            cam.focal_pixels);
        return false;
    }
    if (samples < 1 || samples > 64) {
        dst.errorfmt("ProxyGeometry: samples = {} is outside [1, 64]", samples);
        return false;
    }
    if (!dst.initialized()) {
        OIIO::ImageSpec spec(cam.width, cam.height, 7, OIIO::TypeFloat);
        spec.channelnames = k_proxy_layout.channel_names();
        spec.alpha_channel = -1; // data: coverage is not a premultiplying alpha
        dst.reset(spec);
    }
    if (dst.nchannels() != 7 || dst.spec().format != OIIO::TypeFloat
        || dst.spec().width != cam.width || dst.spec().height != cam.height) {
        dst.errorfmt(
            "ProxyGeometry: dst must be {}x{} with 7 float channels", cam.width, cam.height);
        return false;
    }
    if (!roi.defined())
        roi = dst.roi();
    roi.chbegin = 0, roi.chend = 7;
    std::atomic<int64_t> rows_done { 0 };
    const double total_rows = roi.height();
    OIIO::ImageBufAlgo::parallel_image(roi, OIIO::paropt(nthreads), [&](ROI tile) {
        // Rows of 16 so progress moves smoothly and tiles stay cache-friendly.
        for (int y = tile.ybegin; y < tile.yend; y += 16) {
            ROI band = tile;
            band.ybegin = y, band.yend = std::min(y + 16, tile.yend);
            proxy_geometry_impl(dst, cam, shape, samples, band);
            const int64_t done = rows_done += band.height();
            if (progress)
                progress(done / total_rows);
        }
    });
    return true;
}

Camera
proxy_camera(const OIIO::ImageSpec& spec, const ProxySettings& settings, double* pitch_degrees,
    double* roll_degrees, FovSource* source)
{
    // Camera: explicit parameter > the photo's dfx: metadata > EXIF > 50 mm.
    double hfov = settings.hfov.value_or(0.0), pitch = settings.pitch.value_or(0.0),
           roll = settings.roll.value_or(0.0);
    double meta_hfov = 0, meta_pitch = 0, meta_roll = 0;
    if (get_camera_metadata(spec, meta_hfov, meta_pitch, meta_roll)) {
        if (!settings.hfov)
            hfov = meta_hfov;
        if (!settings.pitch)
            pitch = meta_pitch;
        if (!settings.roll)
            roll = meta_roll;
    }
    if (pitch_degrees)
        *pitch_degrees = pitch;
    if (roll_degrees)
        *roll_degrees = roll;
    // On the display window: an overscan or a crop keeps the full frame's lens.
    return make_camera(spec, hfov, pitch, roll, source);
}

namespace {

/// The camera pose of the proxy: camera= file > world_from_camera= > the
/// photo's dfx:world_from_camera; none is fine (`posed` false). Sets the
/// pitch, roll (and from a file the hfov) of `settings`.
bool
proxy_pose(const OIIO::ImageSpec& spec, ProxySettings& settings, CameraPose& pose, bool& posed,
    std::string* why)
{
    auto fail = [&](const std::string& reason) {
        if (why)
            *why = reason;
        return false;
    };
    posed = false;
    Imath::M44d m;
    if (!settings.camera.empty() && settings.world_from_camera)
        return fail("give camera= or world_from_camera=, not both");
    if (!settings.camera.empty()) {
        CameraFile file;
        if (!read_camera_file(settings.camera, spec.width, spec.height, file, why))
            return false;
        m = file.world_from_camera;
        if (!settings.hfov)
            settings.hfov = file.hfov_degrees;
        posed = true;
    } else if (settings.world_from_camera) {
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c)
                m[r][c] = (*settings.world_from_camera)[size_t(4 * r + c)];
        posed = true;
    }
    if (posed) {
        std::string reason;
        if (!decompose_camera_pose(m, pose, &reason))
            return fail((settings.camera.empty() ? "world_from_camera: " : settings.camera + ": ")
                + reason);
    } else {
        std::string reason;
        if (!get_pose_metadata(spec, pose, posed, &reason))
            return fail("the photo's " + reason);
    }
    if (!posed)
        return true;
    if (settings.pitch || settings.roll)
        return fail("pitch= and roll= cannot be given with a camera pose (camera=, "
                    "world_from_camera= or the photo's dfx:world_from_camera): the pose sets them");
    settings.pitch = pose.pitch_degrees;
    settings.roll = pose.roll_degrees;
    return true;
}

} // namespace

bool
proxy_geometry(ProxyResult& out, const ImageBuf& photo, const ProxySettings& settings_in, ROI roi,
    int nthreads)
{
    const OIIO::ImageSpec& spec = photo.spec();
    if (spec.width <= 0 || spec.height <= 0) {
        out.error("input photo is empty");
        return false;
    }
    ProxySettings settings = settings_in;
    CameraPose pose;
    bool posed = false;
    {
        std::string why;
        if (!proxy_pose(spec, settings, pose, posed, &why)) {
            out.error(why);
            return false;
        }
    }
    FovSource source = FovSource::Default50mm;
    double pitch = 0, roll = 0;
    out.camera = proxy_camera(spec, settings, &pitch, &roll, &source);
    const Camera& cam = out.camera;
    const double hfov_degrees = cam.hfov_radians * 180.0 / k_pi;
    if (source == FovSource::Default50mm)
        out.info("no hfov parameter or EXIF FocalLengthIn35mmFilm: assuming a 50 mm lens (hfov "
            + std::to_string(hfov_degrees) + "°)");

    std::string why;
    if (!proxy_shape_from_settings(cam, settings, out.shape, &why)) {
        out.error(why);
        return false;
    }
    ImageBuf& dst = out.proxy;
    // Rendered in buffer coordinates, then given the photo's windows; a
    // region is in the photo's pixel coordinates.
    if (roi.defined()) {
        roi.xbegin -= spec.x, roi.xend -= spec.x;
        roi.ybegin -= spec.y, roi.yend -= spec.y;
    }
    if (!render_proxy(dst, cam, out.shape, settings.samples, roi, nthreads, settings.progress))
        return out.fail_from(dst);
    OIIO::ImageSpec& meta = dst.specmod();
    meta.x = spec.x, meta.y = spec.y;
    meta.full_x = spec.full_x, meta.full_y = spec.full_y;
    meta.full_width = spec.full_width, meta.full_height = spec.full_height;
    copy_dfx_metadata(meta, spec);
    set_camera_metadata(meta, hfov_degrees, pitch, roll);
    if (posed)
        set_pose_metadata(meta, world_from_camera(pose));
    else
        meta.erase_attribute("dfx:world_from_camera");
    meta.attribute("dfx:proxy", out.shape.describe());

    ROI coverage_roi = dst.roi();
    coverage_roi.chbegin = k_proxy_coverage, coverage_roi.chend = k_proxy_coverage + 1;
    const auto stats = OIIO::ImageBufAlgo::computePixelStats(dst, coverage_roi);
    // PixelStats vectors are indexed by channel number.
    if (stats.max.size() > 6 && stats.max[6] <= 0.0f)
        out.warn(std::string("the ") + proxy_shape_name(settings.shape)
            + " covers no pixel of the photo (check its placement): coverage is 0 everywhere");
    else if (stats.avg.size() > 6)
        out.info("proxy covers " + std::to_string(100.0 * stats.avg[6]) + "% of the image");
    return true;
}

ProxyResult
proxy_geometry(const ImageBuf& photo, const ProxySettings& settings, ROI roi, int nthreads)
{
    ProxyResult out;
    if (!proxy_geometry(out, photo, settings, roi, nthreads) && !out.has_error())
        out.error("ProxyGeometry: failed");
    return out;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const ParamTable<ProxySettings>&
proxy_params()
{
    using S = ProxySettings;
    using K = ProxyShape::Kind;
    static const auto table
        = ParamTable<S>()
              .add("shape", &S::shape,
                  { { "plane", K::Plane }, { "cylinder", K::Cylinder }, { "spindle", K::Spindle },
                      { "sphere", K::Sphere } },
                  "plane, cylinder, spindle or sphere")
              .add("depth", &S::depth,
                  "camera-space depth (m) of the placement points (close-up default)", 1e-4, 1e6)
              .add("depth1", &S::depth1,
                  "cylinder/spindle: camera-space depth (m) of the p1 end; default depth (an "
                  "axis parallel to the image); the radius stays pixels at depth",
                  1e-4, 1e6)
              .add("hfov", &S::hfov,
                  "horizontal field of view (degrees); default the photo's dfx:hfov, else EXIF, "
                  "else 50 mm (0: EXIF, else 50 mm)",
                  0, 179)
              .add("pitch", &S::pitch,
                  "camera pitch (degrees, + looks up); default the photo's dfx:pitch, else 0", -90,
                  90)
              .add("roll", &S::roll, "camera roll (degrees); default the photo's dfx:roll, else 0",
                  -180, 180)
              .add("p0", &S::p0, "cylinder/spindle axis start x,y (pixels)")
              .add("p1", &S::p1, "cylinder/spindle axis end x,y (pixels)")
              .add("center", &S::center,
                  "sphere centre / plane point x,y (pixels); default the image centre (the "
                  "display window's)")
              .add("radius", &S::radius,
                  "sphere/cylinder radius, spindle largest radius (pixels at depth)", 0)
              .add("tilt", &S::tilt, "plane: normal turned towards camera +Y (degrees)", -89, 89)
              .add("yaw", &S::yaw, "plane: normal turned towards camera +X (degrees)", -89, 89)
              .add("exponent", &S::exponent,
                  "spindle profile exponent k in R·sin(πu)^k (1 = pointed ends)", 0.1, 10)
              .add("samples", &S::samples, "silhouette sub-grid per axis", 1, 64)
              .add("camera", &S::camera,
                  "camera file (JSON, Blender's conventions: world_from_camera, up, lens_mm, "
                  "sensor_width_mm, sensor_fit): sets pitch, roll, hfov and dfx:world_from_camera")
              .add("world_from_camera", &S::world_from_camera,
                  "camera pose: row-major 4x4 (16 numbers) from camera space (-Z forward, +Y up) "
                  "to a Y-up scene world, metres; sets pitch, roll and dfx:world_from_camera");
    return table;
}

const OpDecl&
ProxyGeometryOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "ProxyGeometry";
        d.verb = "proxy";
        d.help = "Proxy geometry (plane, cylinder, spindle, sphere): world normals, positions, "
                 "coverage";
        d.description
            = "Paper §4.1. One analytic shape placed by pixel-space parameters and seen by the\n"
              "pinhole camera (hfov = parameter, else the photo's dfx:hfov, else EXIF\n"
              "FocalLengthIn35mmFilm: 2·atan(36/2f), else 50 mm; pitch/roll likewise).\n"
              "A pixel position at depth d is the point of its ray d metres along the view axis;\n"
              "R pixels at depth d are R·d/f metres (f = focal length in pixels).\n"
              "Windows: pixel positions are display-window pixels and the camera is the\n"
              "display window's (an overscan or crop keeps the full frame's lens); the\n"
              "proxy has the photo's data and display windows.\n"
              "  plane:    center=x,y (default image centre), tilt= (normal towards camera +Y),\n"
              "            yaw= (towards +X), degrees; tilt=yaw=0 faces the camera\n"
              "  cylinder: axis p0=x,y -> p1=x,y, radius=R (lateral surface between the ends);\n"
              "            depth1= puts the p1 end at another depth (a receding axis)\n"
              "  spindle:  axis p0 -> p1, radius profile r(u) = R·sin(πu)^exponent, u∈[0,1]\n"
              "  sphere:   center=x,y, radius=R\n"
              "Output (data): N.X N.Y N.Z P.X P.Y P.Z A = unit world normal, world position (m),\n"
              "coverage in [0,1]; N = P = 0 where A = 0. Coverage: pixels whose corners and\n"
              "centre disagree are integrated on a samples×samples sub-grid with a linear\n"
              "silhouette function (exact for straight silhouettes). N and P come from the\n"
              "centre ray, or the hitting sub-grid ray nearest the centre.\n"
              "Metadata: dfx:hfov, dfx:pitch, dfx:roll (degrees), dfx:proxy.\n"
              "Camera pose (camera=FILE.json or world_from_camera=, else the photo's\n"
              "dfx:world_from_camera): a camera placed in a scene's Y-up world; its pitch and\n"
              "roll become dfx:pitch/dfx:roll, its yaw and position relate DropletFX's camera-\n"
              "centred world to the scene (scene_from_dfx = [R_y(yaw) | position]), stored as\n"
              "dfx:world_from_camera. N and P stay in DropletFX's world; mesh lists made on\n"
              "this proxy, and the meshes and sundir= of --dropletrender, are in the scene's.\n"
              "Stack: photo --proxy:shape=...  (pops the photo, used for size and EXIF only;\n"
              "pushes the proxy).";
        d.inputs = { { "photo", PortKind::Colour, "the photo (size and EXIF only)" } };
        d.outputs = { { "proxy", PortKind::Data, "N.X N.Y N.Z P.X P.Y P.Z A" } };
        d.params = proxy_params().declarations();
        d.supports_roi = true; // pixels outside the ROI stay 0 (no coverage)
        return d;
    }();
    return d;
}

bool
ProxyGeometryOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    ProxySettings settings;
    if (!proxy_params().parse(params, settings, ctx))
        return false;
    settings.progress = ctx.progress;
    ProxyResult result = proxy_geometry(*inputs[0].image, settings, ctx.roi, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { Item::data(std::move(result.proxy), "proxy") };
    return true;
}

} // namespace dfx
