// SPDX-License-Identifier: Apache-2.0
#include "grain.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include <OpenImageIO/imagebufalgo_util.h>

#include <dfx/constants.h>
#include <dfx/metadata.h>
#include <dfx/statistics.h>

using OIIO::ImageBuf;

namespace dfx {

const ParamTable<GrainSettings>&
grain_params()
{
    using S = GrainSettings;
    static const auto table
        = ParamTable<S>()
              .add("seed", &S::seed,
                  "noise seed (the same seed, the same grain); under --frames or --manifest each "
                  "frame hashes it with its number unless seed= is given",
                  0, 2147483647)
              .add("block", &S::block, "flat-patch size in pixels", 4, 64)
              .add("levels", &S::levels, "signal-level bins of the noise fit", 1, 256)
              .add("min_blocks", &S::min_blocks, "flat patches a level bin needs", 1, 1000000)
              .add("trim", &S::trim,
                  "patches with variance above trim x the bin's estimate are "
                  "texture, not noise",
                  1.2, 100)
              .add("correlate", &S::correlate,
                  "match the photo's lag-1 noise autocorrelation (0: white "
                  "grain)");
    return table;
}

// ---------------------------------------------------------------------------
// Synthesis
// ---------------------------------------------------------------------------

namespace {

uint64_t
mix64(uint64_t z)
{
    // splitmix64's finaliser.
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

double
white(int x, int y, int c, int seed)
{
    const uint64_t key = (uint64_t(uint32_t(x)) << 32 | uint32_t(y))
        ^ mix64(uint64_t(uint32_t(seed)) << 8 | uint64_t(uint32_t(c) & 0xff));
    const uint64_t h1 = mix64(key), h2 = mix64(h1 ^ 0x9e3779b97f4a7c15ull);
    const double u1 = (double(h1 >> 11) + 0.5) * 0x1.0p-53, u2 = double(h2 >> 11) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * k_pi * u2); // Box-Muller
}

} // namespace

double
grain_beta(double rho)
{
    rho = std::clamp(rho, -0.7, 0.7);
    if (std::abs(rho) < 1e-9)
        return 0.0;
    // ρ(1 + 2β²) = 2β, the root with |β| ≤ 1/√2.
    return (1.0 - std::sqrt(1.0 - 2.0 * rho * rho)) / (2.0 * rho);
}

double
grain_value(int x, int y, int c, int seed, double beta)
{
    if (beta == 0.0)
        return white(x, y, c, seed);
    const double norm = 1.0 / (1.0 + 2.0 * beta * beta); // (1/sqrt(1+2β²))² for k⊗k
    const double k[3] = { beta, 1.0, beta };
    double acc = 0;
    for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i)
            acc += k[i + 1] * k[j + 1] * white(x + i, y + j, c, seed);
    return acc * norm;
}

// ---------------------------------------------------------------------------
// Estimation
// ---------------------------------------------------------------------------

namespace {

int
colour_channels(const ImageBuf& img)
{
    const int n = img.nchannels(), alpha = img.spec().alpha_channel;
    return alpha >= 0 && alpha < n ? std::min(alpha, n) : std::min(n, 3);
}

struct Block {
    double level, sq, lag;
};

// What a B×B block's plane-fit residual e keeps of a noise of unit variance
// whose correlation is that of the separable [β, 1, β] filter (r(±1) =
// 2β/(1 + 2β²), r(±2) = β²/(1 + 2β²) along each axis): with H the hat matrix
// of the plane (1, x − x̄, y − x̄) and M = (I − H) R (I − H),
//   E[Σ e²] = tr M = S,   E[Σ_adjacent e_p e_q] = Σ_adjacent M_pq = L,
// and Σ e² is close to a scaled χ² of tr(M)² / tr(M²) degrees of freedom.
struct BlockMoments {
    double S = 0, L = 0, dof = 0;
};

BlockMoments
block_moments(double beta, int B)
{
    const int N = B * B;
    const double norm = 1.0 + 2.0 * beta * beta;
    auto r1 = [&](int d) {
        d = std::abs(d);
        return d == 0 ? 1.0 : d == 1 ? 2.0 * beta / norm : d == 2 ? beta * beta / norm : 0.0;
    };
    const double xbar = 0.5 * (B - 1), sxx = double(B) * B * (double(B) * B - 1) / 12.0;
    std::vector<double> IH(size_t(N) * N), R(size_t(N) * N);
    for (int p = 0; p < N; ++p)
        for (int q = 0; q < N; ++q) {
            const int px = p % B, py = p / B, qx = q % B, qy = q / B;
            const double h
                = 1.0 / N + (px - xbar) * (qx - xbar) / sxx + (py - xbar) * (qy - xbar) / sxx;
            IH[size_t(p) * N + q] = (p == q ? 1.0 : 0.0) - h;
            R[size_t(p) * N + q] = r1(px - qx) * r1(py - qy);
        }
    auto mul = [&](const std::vector<double>& X, const std::vector<double>& Y) {
        std::vector<double> Z(size_t(N) * N, 0.0);
        for (int i = 0; i < N; ++i)
            for (int k = 0; k < N; ++k) {
                const double x = X[size_t(i) * N + k];
                if (x != 0.0)
                    for (int j = 0; j < N; ++j)
                        Z[size_t(i) * N + j] += x * Y[size_t(k) * N + j];
            }
        return Z;
    };
    const std::vector<double> A = mul(IH, R), M = mul(A, IH);
    BlockMoments m;
    double trA2 = 0;
    for (int i = 0; i < N; ++i) {
        m.S += M[size_t(i) * N + i];
        for (int j = 0; j < N; ++j)
            trA2 += A[size_t(i) * N + j] * A[size_t(j) * N + i];
    }
    for (int p = 0; p < N; ++p) {
        if (p % B + 1 < B)
            m.L += M[size_t(p) * N + p + 1];
        if (p / B + 1 < B)
            m.L += M[size_t(p) * N + p + B];
    }
    m.dof = trA2 > 0 ? m.S * m.S / trA2 : 1.0;
    return m;
}

// β whose expected residual ratio L/S is `ratio` (bisection; L/S grows with β).
double
beta_from_ratio(double ratio, int B)
{
    double lo = -0.7, hi = 0.7;
    const BlockMoments mlo = block_moments(lo, B), mhi = block_moments(hi, B);
    if (ratio <= mlo.L / mlo.S)
        return lo;
    if (ratio >= mhi.L / mhi.S)
        return hi;
    for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        const BlockMoments m = block_moments(mid, B);
        (m.L / m.S < ratio ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

} // namespace

namespace {

// estimate_grain's steps, in its order.

// The flat patches of each colour channel: every B×B block (on a grid from
// the origin) whose nc colour channels are all finite, positive and below
// 0.98 of the image's largest value, with its mean level, the residual Σe²
// of a least-squares plane and the residuals' lag-1 sum (across and down).
std::vector<std::vector<Block>>
flat_blocks(const std::vector<float>& pix, int w, int h, int nch, int nc, int B)
{
    double vmax = 0;
    for (float v : pix)
        if (std::isfinite(v))
            vmax = std::max(vmax, double(v));
    const double clip = 0.98 * vmax;
    std::vector<std::vector<Block>> blocks(static_cast<size_t>(nc));
    const int N = B * B;
    const double xbar = 0.5 * (B - 1), sxx = double(B) * B * (double(B) * B - 1) / 12.0;
    for (int by = 0; by + B <= h; by += B)
        for (int bx = 0; bx + B <= w; bx += B) {
            bool usable = true;
            for (int y = by; y < by + B && usable; ++y)
                for (int x = bx; x < bx + B && usable; ++x)
                    for (int c = 0; c < nc; ++c) {
                        const float v = pix[(size_t(y) * w + x) * nch + c];
                        if (!std::isfinite(v) || v <= 0.0f || v >= clip)
                            usable = false;
                    }
            if (!usable)
                continue;
            for (int c = 0; c < nc; ++c) {
                auto val = [&](int i, int j) {
                    return double(pix[(size_t(by + j) * w + bx + i) * nch + c]);
                };
                // Plane z = m + gx (i − x̄) + gy (j − x̄), least squares on the block.
                double m = 0, gx = 0, gy = 0;
                for (int j = 0; j < B; ++j)
                    for (int i = 0; i < B; ++i) {
                        const double z = val(i, j);
                        m += z, gx += (i - xbar) * z, gy += (j - xbar) * z;
                    }
                m /= N, gx /= sxx, gy /= sxx;
                std::vector<double> e(static_cast<size_t>(N));
                double sq = 0;
                for (int j = 0; j < B; ++j)
                    for (int i = 0; i < B; ++i) {
                        const double r = val(i, j) - (m + gx * (i - xbar) + gy * (j - xbar));
                        e[size_t(j * B + i)] = r;
                        sq += r * r;
                    }
                double lag = 0;
                for (int j = 0; j < B; ++j)
                    for (int i = 0; i < B; ++i) {
                        if (i + 1 < B)
                            lag += e[size_t(j * B + i)] * e[size_t(j * B + i + 1)];
                        if (j + 1 < B)
                            lag += e[size_t(j * B + i)] * e[size_t((j + 1) * B + i)];
                    }
                blocks[size_t(c)].push_back({ m, sq, lag });
            }
        }
    return blocks;
}

// One channel's model from its flat patches `bl`: level bins of trimmed
// median Σe², the grain's correlation β from the pooled residual ratio, each
// bin's variance and the line σ² = a + b·I through them. ch.levels stays
// empty when no bin has min_blocks patches.
void
fit_grain_channel(GrainChannel& ch, const std::vector<Block>& bl, const GrainSettings& s, int B)
{
    if (bl.empty())
        return;
    double lo = bl.front().level, hi = lo;
    for (const Block& b : bl)
        lo = std::min(lo, b.level), hi = std::max(hi, b.level);
    double lag = 0, sq = 0;
    std::vector<double> bin_sq; // the trimmed median Σe² of each kept bin
    // Level bins; when none has min_blocks patches, one bin of them all.
    for (int nb = hi > lo ? s.levels : 1; ch.levels.empty(); nb = 1) {
        std::vector<std::vector<const Block*>> bins(static_cast<size_t>(nb));
        for (const Block& b : bl)
            bins[size_t(std::min(nb - 1, int((b.level - lo) / std::max(1e-30, hi - lo) * nb)))]
                .push_back(&b);
        for (const auto& bin : bins) {
            if (long(bin.size()) < s.min_blocks)
                continue;
            std::vector<double> v;
            for (const Block* b : bin)
                v.push_back(b->sq);
            double est = median(v);
            std::vector<const Block*> kept;
            for (int it = 0; it < 8; ++it) {
                kept.clear();
                std::vector<double> vk;
                for (const Block* b : bin)
                    if (b->sq <= s.trim * est)
                        kept.push_back(b), vk.push_back(b->sq);
                if (vk.empty())
                    break;
                est = median(vk);
            }
            if (long(kept.size()) < s.min_blocks)
                continue;
            GrainLevel lv;
            lv.blocks = long(kept.size());
            for (const Block* b : kept) {
                lv.level += b->level;
                lag += b->lag, sq += b->sq;
            }
            lv.level /= double(kept.size());
            bin_sq.push_back(est);
            ch.levels.push_back(lv);
        }
        if (nb == 1)
            break;
    }
    if (ch.levels.empty())
        return;
    // The grain's correlation from the pooled residual ratio, then each bin's
    // variance: median Σe² / S(β), over the χ² median/mean ratio (1 − 2/(9k))³.
    const double beta = beta_from_ratio(sq > 0 ? lag / sq : 0.0, B);
    const BlockMoments mom = block_moments(beta, B);
    const double chi_median = std::pow(1.0 - 2.0 / (9.0 * mom.dof), 3.0);
    for (size_t i = 0; i < ch.levels.size(); ++i)
        ch.levels[i].variance = bin_sq[i] / mom.S / chi_median;
    // σ² = a + b·I, weighted least squares (weights n / v²).
    double s0 = 0, s1 = 0, s2 = 0, t0 = 0, t1 = 0;
    for (const GrainLevel& lv : ch.levels) {
        const double wgt = double(lv.blocks) / std::max(1e-30, lv.variance * lv.variance);
        s0 += wgt, s1 += wgt * lv.level, s2 += wgt * lv.level * lv.level;
        t0 += wgt * lv.variance, t1 += wgt * lv.level * lv.variance;
    }
    const double det = s0 * s2 - s1 * s1;
    if (ch.levels.size() >= 2 && det > 1e-12 * s0 * s2) {
        ch.b = (s0 * t1 - s1 * t0) / det;
        ch.a = (t0 - ch.b * s1) / s0;
    } else {
        ch.a = t0 / s0;
        ch.b = 0;
    }
    ch.rho = 2.0 * beta / (1.0 + 2.0 * beta * beta);
    ch.beta = s.correlate ? beta : 0.0;
}

} // namespace

std::vector<GrainChannel>
estimate_grain(const ImageBuf& photo, const GrainSettings& s, Result& report)
{
    const int w = photo.spec().width, h = photo.spec().height, nch = photo.nchannels();
    const int nc = colour_channels(photo), B = s.block;
    std::vector<float> pix(size_t(w) * h * size_t(nch));
    photo.get_pixels(photo.roi(), OIIO::TypeFloat, pix.data());
    const std::vector<std::vector<Block>> blocks = flat_blocks(pix, w, h, nch, nc, B);

    std::vector<GrainChannel> out(static_cast<size_t>(nc));
    for (int c = 0; c < nc; ++c)
        fit_grain_channel(out[size_t(c)], blocks[size_t(c)], s, B);
    for (int c = 0; c < nc; ++c) {
        const GrainChannel& ch = out[size_t(c)];
        if (ch.levels.empty())
            report.warnfmt("Grain: channel {} of the photo has fewer than min_blocks={} flat, "
                           "unclipped {}x{} patches: no grain model, no grain added to it",
                c, s.min_blocks, B, B);
        else if (ch.levels.size() == 1)
            report.warnfmt("Grain: channel {} has flat patches at one signal level only ({:.4g}): "
                           "its noise is taken as constant (b = 0)",
                c, ch.levels[0].level);
        for (const GrainLevel& lv : ch.levels)
            report.infofmt("Grain: channel {} level {:.4g}: sigma {:.4g} ({} flat patches)", c,
                lv.level, std::sqrt(lv.variance), lv.blocks);
        report.infofmt("Grain: channel {}: sigma^2 = {:.4g} + {:.4g} I, lag-1 correlation {:.3f} "
                       "(kernel side weight {:.3f})",
            c, ch.a, ch.b, ch.rho, ch.beta);
    }
    return out;
}

// ---------------------------------------------------------------------------
// The working form
// ---------------------------------------------------------------------------

namespace {

std::string
describe(const ImageBuf& buf, const char* role)
{
    const OIIO::ImageSpec& s = buf.spec();
    return std::string(role) + " (" + std::to_string(s.width) + "x" + std::to_string(s.height)
        + ", " + std::to_string(s.nchannels) + " channels)";
}

} // namespace

bool
grain(GrainResult& out, const ImageBuf& photo, const ImageBuf& final_image, const ImageBuf& M,
    const GrainSettings& s, OIIO::ROI roi, int nthreads)
{
    if (!require_no_roi(out, roi,
            "Grain: a region of interest is not supported (the noise model "
            "is fitted on the whole photo)"))
        return false;
    const ImageBuf* images[] = { &photo, &final_image, &M };
    const char* roles[] = { "the photo (first input)", "the final composite (second input)",
        "the coverage M (third input)" };
    for (int k = 0; k < 3; ++k)
        if (!images[k]->initialized() || images[k]->nchannels() < 1) {
            out.errorfmt("Grain: {} is empty", roles[k]);
            return false;
        }
    for (int k = 1; k < 3; ++k) {
        const OIIO::ImageSpec &a = photo.spec(), &b = images[k]->spec();
        if (a.width != b.width || a.height != b.height) {
            out.errorfmt("Grain: size mismatch between {} and {}", describe(photo, roles[0]),
                describe(*images[k], roles[k]));
            return false;
        }
    }
    if (final_image.nchannels() != photo.nchannels()) {
        out.errorfmt("Grain: channel count mismatch between {} and {}", describe(photo, roles[0]),
            describe(final_image, roles[1]));
        return false;
    }
    const int w = photo.spec().width, h = photo.spec().height, nch = photo.nchannels();
    std::vector<float> P(size_t(w) * h * nch), F(P.size()), A(size_t(w) * h);
    photo.get_pixels(photo.roi(), OIIO::TypeFloat, P.data());
    final_image.get_pixels(final_image.roi(), OIIO::TypeFloat, F.data());
    OIIO::ROI first = M.roi();
    first.chend = first.chbegin + 1;
    M.get_pixels(first, OIIO::TypeFloat, A.data());
    const int nc = colour_channels(photo);

    // Changed pixels; their values must be finite.
    std::vector<uint8_t> changed(size_t(w) * h, 0);
    for (size_t i = 0; i < changed.size(); ++i) {
        for (int c = 0; c < nch; ++c)
            if (P[i * nch + c] != F[i * nch + c]
                || std::isnan(P[i * nch + c]) != std::isnan(F[i * nch + c]))
                changed[i] = 1;
        if (!changed[i])
            continue;
        ++out.changed;
        for (int c = 0; c < nc; ++c)
            if (!std::isfinite(F[i * nch + c]) || !std::isfinite(P[i * nch + c])) {
                out.errorfmt("Grain: {} has a non-finite value at pixel ({}, {}), channel {}",
                    std::isfinite(P[i * nch + c]) ? roles[1] : roles[0], long(i) % w, long(i) / w,
                    c);
                return false;
            }
        if (!std::isfinite(A[i])) {
            out.errorfmt(
                "Grain: {} is not finite at pixel ({}, {})", roles[2], long(i) % w, long(i) / w);
            return false;
        }
    }
    out.channels = estimate_grain(photo, s, out);
    out.image = final_image;
    OIIO::ImageSpec& spec = out.image.specmod();
    std::vector<float> ga, gb, gr;
    for (const GrainChannel& ch : out.channels)
        ga.push_back(float(ch.a)), gb.push_back(float(ch.b)), gr.push_back(float(ch.rho));
    set_float_array(spec, "dfx:grain_a", ga);
    set_float_array(spec, "dfx:grain_b", gb);
    set_float_array(spec, "dfx:grain_rho", gr);
    spec.attribute("dfx:grain_seed", s.seed);
    out.infofmt(
        "Grain: {} changed pixels of {} receive grain (seed {})", out.changed, long(w) * h, s.seed);
    if (out.changed == 0)
        return true;
    if (out.image.spec().format != OIIO::TypeFloat || !out.image.localpixels()) {
        ImageBuf tmp;
        tmp.copy(out.image, OIIO::TypeFloat);
        out.image = std::move(tmp);
    }
    ImageBuf& dst = out.image;
    const int xo = dst.spec().x, yo = dst.spec().y;
    OIIO::ImageBufAlgo::parallel_image(dst.roi(), OIIO::paropt(nthreads), [&](OIIO::ROI tile) {
        for (int y = tile.ybegin; y < tile.yend; ++y)
            for (int x = tile.xbegin; x < tile.xend; ++x) {
                const size_t i = size_t(y - yo) * w + size_t(x - xo);
                if (!changed[i])
                    continue;
                float* px = static_cast<float*>(dst.pixeladdr(x, y));
                const double keep = 1.0 - std::clamp(double(A[i]), 0.0, 1.0);
                for (int c = 0; c < nc; ++c) {
                    const GrainChannel& ch = out.channels[size_t(c)];
                    if (ch.levels.empty())
                        continue;
                    const double var
                        = ch.variance(F[i * nch + c]) - keep * keep * ch.variance(P[i * nch + c]);
                    if (!(var > 0))
                        continue;
                    px[c] = float(
                        F[i * nch + c] + std::sqrt(var) * grain_value(x, y, c, s.seed, ch.beta));
                }
            }
    });
    return true;
}

GrainResult
grain(const ImageBuf& photo, const ImageBuf& final_image, const ImageBuf& M,
    const GrainSettings& settings, OIIO::ROI roi, int nthreads)
{
    GrainResult result;
    grain(result, photo, final_image, M, settings, roi, nthreads);
    return result;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const OpDecl&
GrainOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "Grain";
        d.verb = "grain";
        d.help = "Add the photo's noise (per channel, level-dependent) to the changed pixels of a "
                 "composite";
        d.description
            = "Noise model per colour channel from flat, unclipped block x block patches of the\n"
              "photo (plane removed, trimmed median per signal-level bin):\n"
              "    sigma_c^2(I) = a_c + b_c I,   lag-1 autocorrelation rho_c\n"
              "Grain: a unit Gaussian per pixel from a hash of (x, y, channel, seed), filtered\n"
              "by k x k, k = [beta, 1, beta]/sqrt(1 + 2 beta^2) (lag-1 correlation rho_c);\n"
              "deterministic for any thread count. Only pixels where final != photo change,\n"
              "by grain of variance max(0, sigma^2(I_f) - (1 - M)^2 sigma^2(I)): the\n"
              "composite keeps (1 - M) of the photo's own noise. Metadata dfx:grain_a,\n"
              "dfx:grain_b, dfx:grain_rho (per channel), dfx:grain_seed. No changed pixel:\n"
              "the final is pushed unchanged.\n"
              "Stack: photo final M --grain   (pops 3, pushes the final with grain)";
        d.inputs = { { "photo", PortKind::Colour, "the original photo" },
            { "final", PortKind::Colour, "the composite (e.g. from --diffcomp)" },
            { "M", PortKind::Data,
                "droplet coverage in [0,1] (first channel; 1 everywhere: "
                "every changed pixel is rendered)" } };
        d.outputs = { { "final", PortKind::Colour, "the composite with grain" } };
        d.params = grain_params().declarations();
        return d;
    }();
    return d;
}

bool
GrainOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    GrainSettings settings;
    if (!grain_params().parse(params, settings, ctx))
        return false;
    // Each frame of a sequence has its own grain unless seed= fixes it.
    settings.seed = int(ctx.seed_for_frame(unsigned(settings.seed), params.has("seed")));
    GrainResult result
        = grain(*inputs[0].image, *inputs[1].image, *inputs[2].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    if (result.changed == 0) {
        outputs = { inputs[1] }; // nothing rendered: identity is free
        return true;
    }
    outputs = { Item::colour(std::move(result.image), inputs[1].colorspace, "grain") };
    return true;
}

} // namespace dfx
