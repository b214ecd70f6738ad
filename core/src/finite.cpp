// SPDX-License-Identifier: Apache-2.0
#include <dfx/finite.h>

#include <cmath>
#include <vector>

#include <OpenImageIO/strutil.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <dfx/parallel.h>
#include <dfx/result.h>

using OIIO::ImageBuf;
using OIIO::ROI;
using OIIO::Strutil::fmt::format;

namespace dfx {

namespace {

void
count_value(float v, NonFiniteCount& found, int x, int y, int c)
{
    if (std::isfinite(v))
        return;
    if (found.count() == 0) {
        found.x = x;
        found.y = y;
        found.channel = c;
    }
    if (std::isnan(v))
        ++found.nan;
    else
        ++found.inf;
}

// One row of the ROI; float pixels in memory are read directly, anything else
// through a float iterator.
NonFiniteCount
scan_row(const ImageBuf& image, const ROI& roi, int y)
{
    NonFiniteCount found;
    const bool direct = image.spec().format == OIIO::TypeFloat && image.localpixels();
    if (direct) {
        const int nch = image.nchannels();
        for (int z = roi.zbegin; z < roi.zend; ++z) {
            const float* p = static_cast<const float*>(image.pixeladdr(roi.xbegin, y, z));
            for (int x = roi.xbegin; x < roi.xend; ++x, p += nch)
                for (int c = roi.chbegin; c < roi.chend; ++c)
                    count_value(p[c], found, x, y, c);
        }
        return found;
    }
    ROI row = roi;
    row.ybegin = y;
    row.yend = y + 1;
    for (ImageBuf::ConstIterator<float> it(image, row); !it.done(); ++it)
        for (int c = roi.chbegin; c < roi.chend; ++c)
            count_value(it[c], found, it.x(), it.y(), c);
    return found;
}

} // namespace

NonFiniteCount
find_non_finite(const ImageBuf& image, ROI roi, int nthreads)
{
    NonFiniteCount total;
    if (!image.initialized())
        return total;
    if (!roi.defined())
        roi = image.roi();
    roi.chend = std::min(roi.chend, image.nchannels());
    // Integer pixels cannot hold a NaN: nothing to scan.
    if (!image.spec().format.is_floating_point())
        return total;
    // Per-row results, combined in row order: the count and the first one do
    // not depend on how rows were split among threads.
    std::vector<NonFiniteCount> rows(size_t(std::max(0, roi.height())));
    run_with_threads(nthreads, [&] {
        tbb::parallel_for(tbb::blocked_range<int>(roi.ybegin, roi.yend),
            [&](const tbb::blocked_range<int>& range) {
                for (int y = range.begin(); y < range.end(); ++y)
                    rows[size_t(y - roi.ybegin)] = scan_row(image, roi, y);
            });
    });
    for (const NonFiniteCount& row : rows) {
        if (row.count() && total.count() == 0) {
            total.x = row.x;
            total.y = row.y;
            total.channel = row.channel;
        }
        total.nan += row.nan;
        total.inf += row.inf;
    }
    return total;
}

NonFiniteCount
find_non_finite(const MeshList& meshes)
{
    NonFiniteCount found;
    for (size_t m = 0; m < meshes.size(); ++m) {
        const TriangleMesh& mesh = meshes[m];
        for (size_t v = 0; v < mesh.positions.size(); ++v)
            for (int c = 0; c < 3; ++c)
                count_value(mesh.positions[v][c], found, int(m), int(v), c);
        for (size_t v = 0; v < mesh.normals.size(); ++v)
            for (int c = 0; c < 3; ++c)
                count_value(mesh.normals[v][c], found, int(m), int(v), 3 + c);
    }
    return found;
}

namespace {

std::string
counts_text(const NonFiniteCount& found)
{
    std::string text;
    if (found.nan)
        text = format("{} NaN", found.nan);
    if (found.inf)
        text += format("{}{} infinite", text.empty() ? "" : " and ", found.inf);
    return text + (found.count() == 1 ? " value" : " values");
}

} // namespace

std::string
describe_non_finite(const NonFiniteCount& found, const ImageBuf& image)
{
    const auto& names = image.spec().channelnames;
    const std::string channel = found.channel < int(names.size())
        ? "'" + names[size_t(found.channel)] + "'"
        : std::to_string(found.channel);
    return format(
        "{} (first at pixel ({}, {}), channel {})", counts_text(found), found.x, found.y, channel);
}

std::string
describe_non_finite(const NonFiniteCount& found, const MeshList& meshes)
{
    const std::string name = found.x < int(meshes.size()) ? meshes[size_t(found.x)].name : "";
    return format("{} in vertex {} (first in mesh {}{}, vertex {})", counts_text(found),
        found.channel < 3 ? "positions" : "normals", found.x,
        name.empty() ? std::string() : " '" + name + "'", found.y);
}

bool
require_finite(Result& out, const ImageBuf& image, const std::string& role, int nthreads)
{
    const NonFiniteCount found = find_non_finite(image, {}, nthreads);
    if (!found)
        return true;
    out.error(role + " has " + describe_non_finite(found, image)
        + "; NaN and infinite pixels are refused (docs/design.md §14)");
    return false;
}

bool
require_finite(ImageBuf& dst, const ImageBuf& image, const std::string& role, int nthreads)
{
    Result result;
    if (require_finite(result, image, role, nthreads))
        return true;
    dst.errorfmt("{}", result.geterror());
    return false;
}

} // namespace dfx
