// SPDX-License-Identifier: Apache-2.0
// What an operator's C++ form returns besides its pixels: the error (like
// ImageBuf's errorfmt / has_error / geterror), warnings and informational
// lines (docs/adding-an-operator.md, "The contract").
//
// An operator that writes one image and reports nothing else returns its
// errors on that ImageBuf, as ImageBufAlgo does. One that writes several
// images, meshes, or figures worth telling the user derives its result from
// Result, e.g.
//   struct HeightfieldResult : Result { ImageBuf heightfield; HeightfieldReport report; };
// and the host prints the warnings and, with -v, the infos.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/strutil.h>

#include <dfx/mesh.h>

namespace dfx {

struct OpContext;

class Result {
public:
    /// Record an error; several are kept, one per line, as ImageBuf does.
    void error(std::string message)
    {
        if (!m_error.empty())
            m_error += '\n';
        m_error += std::move(message);
    }
    template <typename... Args> void errorfmt(const char* fmt, const Args&... args)
    {
        error(OIIO::Strutil::fmt::format(fmt, args...));
    }
    bool has_error() const { return !m_error.empty(); }
    /// The error text; clears it unless `clear` is false.
    std::string geterror(bool clear = true) const
    {
        std::string e = m_error;
        if (clear)
            m_error.clear();
        return e;
    }
    /// Take over the error of an ImageBuf a step wrote into (prefixed), and
    /// return false, so a kernel can `return result.fail_from(buf, "...: ")`.
    bool fail_from(const OIIO::ImageBuf& buf, const std::string& prefix = {})
    {
        const std::string why = buf.has_error() ? buf.geterror() : std::string("failed");
        error(prefix + why);
        return false;
    }

    void warn(std::string message) { m_warnings.push_back(std::move(message)); }
    template <typename... Args> void warnfmt(const char* fmt, const Args&... args)
    {
        warn(OIIO::Strutil::fmt::format(fmt, args...));
    }
    void info(std::string message) { m_infos.push_back(std::move(message)); }
    template <typename... Args> void infofmt(const char* fmt, const Args&... args)
    {
        info(OIIO::Strutil::fmt::format(fmt, args...));
    }
    const std::vector<std::string>& warnings() const { return m_warnings; }
    const std::vector<std::string>& infos() const { return m_infos; }

private:
    mutable std::string m_error;
    std::vector<std::string> m_warnings, m_infos;
};

/// The result of an operator that makes meshes (RestingDroplets,
/// HangingDropletGen, SmoothMeshes).
struct MeshResult : Result {
    MeshList meshes;
};

/// For operators that compute on whole images (a global fit, meshes): a
/// defined ROI is an error on `out` saying why. True when there is none.
inline bool
require_no_roi(Result& out, OIIO::ROI roi, const char* why)
{
    if (!roi.defined())
        return true;
    out.error(why);
    return false;
}

/// Hand a result's warnings and infos to the host; on error fail `ctx` with
/// the error (prefixed by `context`, e.g. the input it concerns). Returns
/// !result.has_error().
bool forward_result(const Result& result, OpContext& ctx, const std::string& context = {});

} // namespace dfx
