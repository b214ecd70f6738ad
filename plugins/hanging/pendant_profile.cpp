// SPDX-License-Identifier: Apache-2.0
#include "pendant_profile.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/strutil.h>

#include <dfx/constants.h>

namespace dfx {

namespace {

struct State {
    double x, z, phi, v;
};

State
derivative(const State& y, double b, double inv_l2)
{
    // sin φ / x → dφ/ds at the apex (x → 0): there it is 1/b; the integration
    // starts off the axis, so x > 0 except on a profile that closes (stopped).
    const double sx = y.x > 1e-300 ? std::sin(y.phi) / y.x : 1.0 / b;
    return { std::cos(y.phi), std::sin(y.phi), 2.0 / b - y.z * inv_l2 - sx,
        k_pi * y.x * y.x * std::sin(y.phi) };
}

State
axpy(const State& y, double h, const State& k)
{
    return { y.x + h * k.x, y.z + h * k.z, y.phi + h * k.phi, y.v + h * k.v };
}

} // namespace

bool
pendant_profile(double b, double capillary_length, double phi_end,
    std::vector<PendantPoint>& profile, int steps)
{
    profile.clear();
    if (!(b > 0) || !(capillary_length > 0) || !(phi_end > 0) || phi_end >= k_pi || steps < 4)
        return false;
    const double inv_l2 = 1.0 / (capillary_length * capillary_length);
    const double h = b / steps;
    // Series start at s0 (curvature 1/b at the apex): x = s, z = s²/(2b), φ = s/b,
    // V = π s⁴/(8b) (a paraboloid of revolution), errors O(s0³).
    const double s0 = 1e-4 * b;
    State y { s0, s0 * s0 / (2 * b), s0 / b, k_pi * s0 * s0 * s0 * s0 / (8 * b) };
    double s = s0;
    profile.push_back({ 0, 0, 0, 0, 0 });
    profile.push_back({ s, y.x, y.z, y.phi, y.v });
    const long max_steps = 200L * steps;
    for (long k = 0; k < max_steps; ++k) {
        const State k1 = derivative(y, b, inv_l2);
        if (k1.phi <= 0.0)
            return false; // φ stopped growing: no static profile reaches phi_end
        const State k2 = derivative(axpy(y, 0.5 * h, k1), b, inv_l2);
        const State k3 = derivative(axpy(y, 0.5 * h, k2), b, inv_l2);
        const State k4 = derivative(axpy(y, h, k3), b, inv_l2);
        State next = { y.x + h / 6 * (k1.x + 2 * k2.x + 2 * k3.x + k4.x),
            y.z + h / 6 * (k1.z + 2 * k2.z + 2 * k3.z + k4.z),
            y.phi + h / 6 * (k1.phi + 2 * k2.phi + 2 * k3.phi + k4.phi),
            y.v + h / 6 * (k1.v + 2 * k2.v + 2 * k3.v + k4.v) };
        if (next.x <= 0.0)
            return false; // closed before phi_end
        if (next.phi >= phi_end) {
            // Last point exactly at phi_end: a final RK4 step of the length that
            // the linear estimate of φ(s) gives, repeated once (φ is smooth).
            double t = h * (phi_end - y.phi) / (next.phi - y.phi);
            State end = y;
            for (int it = 0; it < 3; ++it) {
                const State a1 = derivative(y, b, inv_l2);
                const State a2 = derivative(axpy(y, 0.5 * t, a1), b, inv_l2);
                const State a3 = derivative(axpy(y, 0.5 * t, a2), b, inv_l2);
                const State a4 = derivative(axpy(y, t, a3), b, inv_l2);
                end = { y.x + t / 6 * (a1.x + 2 * a2.x + 2 * a3.x + a4.x),
                    y.z + t / 6 * (a1.z + 2 * a2.z + 2 * a3.z + a4.z),
                    y.phi + t / 6 * (a1.phi + 2 * a2.phi + 2 * a3.phi + a4.phi),
                    y.v + t / 6 * (a1.v + 2 * a2.v + 2 * a3.v + a4.v) };
                const double dphi = derivative(end, b, inv_l2).phi;
                if (!(dphi > 0))
                    break;
                t += (phi_end - end.phi) / dphi;
            }
            profile.push_back({ s + t, end.x, end.z, end.phi, end.v });
            return true;
        }
        y = next;
        s += h;
        profile.push_back({ s, y.x, y.z, y.phi, y.v });
    }
    return false;
}

namespace {

// V(b) of the profile ending at phi_end; −1 where there is none.
double
volume_of(double b, double l, double phi_end)
{
    std::vector<PendantPoint> p;
    return pendant_profile(b, l, phi_end, p) ? p.back().volume : -1.0;
}

} // namespace

double
pendant_max_volume(double l, double phi_end, double* apex_radius)
{
    // Scan b = ℓ·10^u, u ∈ [−2, 1]; V grows with b up to the detach limit.
    int best = -1;
    double best_v = -1;
    const int n = 120;
    auto b_at = [&](int k) { return l * std::pow(10.0, -2.0 + 3.0 * k / n); };
    for (int k = 0; k <= n; ++k) {
        const double v = volume_of(b_at(k), l, phi_end);
        if (v > best_v)
            best_v = v, best = k;
    }
    if (best < 0)
        return 0;
    // Refine between the neighbours: golden section (a missing profile counts
    // as −1, so the search stays on the static side of a cliff).
    double lo = b_at(std::max(best - 1, 0)), hi = b_at(std::min(best + 1, n));
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double c = hi - g * (hi - lo), d = lo + g * (hi - lo);
    double vc = volume_of(c, l, phi_end), vd = volume_of(d, l, phi_end);
    for (int it = 0; it < 40; ++it) {
        if (vc >= vd) {
            hi = d, d = c, vd = vc;
            c = hi - g * (hi - lo), vc = volume_of(c, l, phi_end);
        } else {
            lo = c, c = d, vc = vd;
            d = lo + g * (hi - lo), vd = volume_of(d, l, phi_end);
        }
    }
    const double b = vc >= vd ? c : d;
    const double v = std::max(vc, vd);
    if (v > best_v) {
        best_v = v;
        if (apex_radius)
            *apex_radius = b;
    } else if (apex_radius) {
        *apex_radius = b_at(best);
    }
    return best_v;
}

bool
pendant_for_volume(double volume, double l, double phi_end, std::vector<PendantPoint>& profile,
    double* apex_radius, std::string* why)
{
    using OIIO::Strutil::fmt::format;
    auto bond = [&](double v) {
        const double r = std::cbrt(3.0 * v / (4.0 * k_pi));
        return (r / l) * (r / l);
    };
    profile.clear();
    double b_max = 0;
    const double v_max = pendant_max_volume(l, phi_end, &b_max);
    if (!(volume > 0) || !(volume <= v_max)) {
        if (why)
            *why = format("a drop of {:.3g} mm³ (Bond number {:.3g}) is too large to hang: the "
                          "largest static pendant drop with a {:.0f}° contact angle holds "
                          "{:.3g} mm³ (Bond number {:.3g}, capillary length {} mm)",
                volume * 1e9, bond(volume), phi_end * 180 / k_pi, v_max * 1e9, bond(v_max),
                l * 1e3);
        return false;
    }
    // V(b) grows on (0, b_max]: bisection in log b.
    double lo = 1e-6 * l, hi = b_max;
    for (int it = 0; it < 100 && hi / lo > 1 + 1e-13; ++it) {
        const double mid = std::sqrt(lo * hi);
        const double v = volume_of(mid, l, phi_end);
        (v >= 0 && v < volume ? lo : hi) = mid;
    }
    const double b = std::sqrt(lo * hi);
    if (apex_radius)
        *apex_radius = b;
    if (!pendant_profile(b, l, phi_end, profile)) {
        if (why)
            *why = format("no static pendant profile for b = {} m", b);
        return false;
    }
    return true;
}

} // namespace dfx
