// SPDX-License-Identifier: Apache-2.0
#include <dfx/budget.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>

#include <OpenImageIO/strutil.h>

namespace dfx {

namespace {

std::atomic<std::uint64_t> g_budget { 0 }; // 0 = the default
std::mutex g_source_mutex;
std::string g_source;

/// A cgroup limit file: a number of bytes, or "max" (none) -> 0.
std::uint64_t
read_cgroup_limit(const char* path)
{
    std::ifstream f(path);
    std::string text;
    if (!(f >> text) || text == "max")
        return 0;
    char* end = nullptr;
    errno = 0;
    const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
    return errno == 0 && end && *end == '\0' ? std::uint64_t(v) : 0;
}

} // namespace

std::uint64_t
usable_memory_bytes()
{
    const long pages = sysconf(_SC_PHYS_PAGES), page_size = sysconf(_SC_PAGE_SIZE);
    std::uint64_t bytes = pages > 0 && page_size > 0
        ? std::uint64_t(pages) * std::uint64_t(page_size)
        : std::uint64_t(4) << 30; // unknown: assume 4 GiB
    // A container's limit (cgroup v2, then v1; v1 reports "no limit" as a huge number).
    for (const char* path :
        { "/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes" }) {
        const std::uint64_t limit = read_cgroup_limit(path);
        if (limit > 0 && limit < bytes)
            bytes = limit;
    }
    struct rlimit as { };
    if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY
        && std::uint64_t(as.rlim_cur) < bytes)
        bytes = std::uint64_t(as.rlim_cur);
    return bytes;
}

std::uint64_t
default_memory_budget()
{
    return usable_memory_bytes() / 2;
}

std::uint64_t
memory_budget()
{
    const std::uint64_t b = g_budget.load(std::memory_order_relaxed);
    return b ? b : default_memory_budget();
}

void
set_memory_budget(std::uint64_t bytes, const std::string& source)
{
    std::lock_guard<std::mutex> lock(g_source_mutex);
    g_budget.store(bytes, std::memory_order_relaxed);
    g_source = bytes ? source : std::string();
}

std::string
describe_memory_budget()
{
    std::string source;
    {
        std::lock_guard<std::mutex> lock(g_source_mutex);
        source = g_source;
    }
    if (g_budget.load(std::memory_order_relaxed) && !source.empty())
        return format_bytes(double(memory_budget())) + " (" + source + ")";
    return format_bytes(double(memory_budget())) + " (half of the "
        + format_bytes(double(usable_memory_bytes())) + " of memory; --maxmem to change)";
}

bool
parse_memory_size(const std::string& text_in, std::uint64_t& bytes)
{
    std::string text = OIIO::Strutil::strip(text_in);
    if (text.empty())
        return false;
    double scale = 1.0;
    // Optional unit, with an optional "iB"/"B": 2G, 2GB, 2GiB, 512m.
    std::string lower = OIIO::Strutil::lower(text);
    for (const char* suffix : { "ib", "b" })
        if (lower.size() > std::strlen(suffix) && OIIO::Strutil::ends_with(lower, suffix)
            && std::isalpha(
                static_cast<unsigned char>(lower[lower.size() - std::strlen(suffix) - 1]))) {
            lower.resize(lower.size() - std::strlen(suffix));
            break;
        }
    const char unit = lower.empty() ? 0 : lower.back();
    const char* units = "kmgt";
    if (const char* u = unit ? std::strchr(units, unit) : nullptr) {
        scale = std::ldexp(1.0, 10 * int(u - units + 1));
        lower.pop_back();
    }
    if (lower.empty() || !(std::isdigit(static_cast<unsigned char>(lower[0])) || lower[0] == '.'))
        return false; // no sign, no "inf", no "nan"
    char* end = nullptr;
    errno = 0;
    const double value = std::strtod(lower.c_str(), &end);
    if (errno != 0 || !end || *end != '\0' || !std::isfinite(value) || value < 0)
        return false;
    const double b = std::floor(value * scale);
    if (!(b <= std::ldexp(1.0, 62)))
        return false;
    bytes = std::uint64_t(b);
    return true;
}

std::string
format_bytes(double bytes)
{
    using OIIO::Strutil::fmt::format;
    if (!std::isfinite(bytes))
        return "an unbounded amount of memory";
    const char* units[] = { "KiB", "MiB", "GiB", "TiB", "PiB", "EiB" };
    if (bytes < 1024.0)
        return format("{:.0f} bytes", bytes);
    int k = -1;
    while (bytes >= 1024.0 && k < 5) {
        bytes /= 1024.0;
        ++k;
    }
    return format(bytes < 10.0 ? "{:.2f} {}" : "{:.1f} {}", bytes, units[k]);
}

bool
check_memory(double bytes, const std::string& what, std::string* why)
{
    const double budget = double(memory_budget());
    if (bytes <= budget) // false for NaN: a NaN estimate is refused
        return true;
    if (why)
        *why = what + " would need " + format_bytes(bytes) + ", more than the memory budget of "
            + describe_memory_budget();
    return false;
}

} // namespace dfx
