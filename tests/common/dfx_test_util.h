// SPDX-License-Identifier: Apache-2.0
// Small helpers shared by the test suites: a private temporary folder, running
// a command, tiny images built in code, image differences.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>
#include <sys/wait.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

namespace dfx_test {

/// The Blender executable for the cross-checks against Cycles: $DFX_BLENDER,
/// else `blender` on $PATH, else "" (not installed).
inline std::string
find_blender()
{
    if (const char* env = std::getenv("DFX_BLENDER"))
        return std::filesystem::exists(env) ? std::string(env) : std::string();
    const char* path = std::getenv("PATH");
    std::string dirs = path ? path : "/usr/bin:/bin";
    size_t start = 0;
    while (start <= dirs.size()) {
        const size_t end = std::min(dirs.find(':', start), dirs.size());
        const std::filesystem::path candidate
            = std::filesystem::path(dirs.substr(start, end - start)) / "blender";
        std::error_code ec;
        if (end > start && std::filesystem::is_regular_file(candidate, ec))
            return candidate.string();
        start = end + 1;
    }
    return "";
}

/// In a test that renders a reference with Blender Cycles: skip it, saying
/// why and how to run it, when Blender is not installed.
#define DFX_REQUIRE_BLENDER(variable)                                                              \
    const std::string variable = dfx_test::find_blender();                                         \
    if (variable.empty())                                                                          \
    GTEST_SKIP() << "Blender is not installed, so this cross-check against Blender Cycles "        \
                    "(an independent renderer) is skipped; install it (apt-get install "           \
                    "blender, or bash scripts/dfx.sh test) or set DFX_BLENDER to its path"

/// A fresh folder under $TMPDIR, removed at the end of the scope.
class TempDir {
public:
    TempDir()
    {
        std::string tmpl = (std::filesystem::temp_directory_path() / "dfxtest-XXXXXX").string();
        if (!mkdtemp(tmpl.data()))
            std::abort();
        m_path = tmpl;
    }
    ~TempDir()
    {
        std::error_code ec;
        std::filesystem::remove_all(m_path, ec);
    }
    std::string file(const std::string& name) const { return (m_path / name).string(); }
    const std::filesystem::path& path() const { return m_path; }

private:
    std::filesystem::path m_path;
};

struct CommandResult {
    int exit_code = -1;
    std::string output; ///< stdout and stderr together
};

/// Run a shell command, capturing stdout+stderr.
inline CommandResult
run_command(const std::string& command)
{
    CommandResult result;
    FILE* pipe = popen((command + " 2>&1").c_str(), "r");
    if (!pipe)
        return result;
    char buffer[4096];
    size_t n;
    while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0)
        result.output.append(buffer, n);
    const int status = pclose(pipe);
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return result;
}

inline std::string
dfxtool_path()
{
    return std::string(DFX_BUILD_DIR) + "/bin/dfxtool";
}

inline std::string
bundled_config()
{
    return DFX_TEST_OCIO_CONFIG;
}

/// A ramp through [lo, hi]: every pixel and channel gets its own value,
/// v = lo + (hi − lo)·k/(N − 1) for the k-th of N samples in scanline order.
inline OIIO::ImageBuf
make_ramp(int width, int height, int nchannels, float lo, float hi)
{
    OIIO::ImageBuf buf(OIIO::ImageSpec(width, height, nchannels, OIIO::TypeFloat));
    const double n = double(width) * height * nchannels;
    std::vector<float> px(nchannels);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            for (int c = 0; c < nchannels; ++c) {
                const double k = (double(y) * width + x) * nchannels + c;
                px[c] = float(lo + (hi - lo) * k / (n - 1));
            }
            buf.setpixel(x, y, px.data(), nchannels);
        }
    return buf;
}

/// Uniform random image in [lo, hi) from a fixed seed.
inline OIIO::ImageBuf
make_noise(int width, int height, int nchannels, int seed, float lo = 0.0f, float hi = 1.0f)
{
    OIIO::ImageBuf buf(OIIO::ImageSpec(width, height, nchannels, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::noise(buf, "uniform", lo, hi, /*mono=*/false, seed);
    return buf;
}

/// max |a − b| over all pixels and channels (sizes must match).
inline double
max_abs_difference(const OIIO::ImageBuf& a, const OIIO::ImageBuf& b)
{
    auto comp = OIIO::ImageBufAlgo::compare(a, b, 0.0f, 0.0f);
    return comp.maxerror;
}

} // namespace dfx_test
