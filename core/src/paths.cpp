// SPDX-License-Identifier: Apache-2.0
#include <dfx/paths.h>

#include <dlfcn.h>

#include <filesystem>

namespace fs = std::filesystem;

namespace dfx {

std::string
install_prefix()
{
    // dladdr on a function of this library names the file it was loaded from,
    // whichever executable loaded it.
    Dl_info info {};
    if (!dladdr(reinterpret_cast<void*>(&install_prefix), &info) || !info.dli_fname)
        return {};
    std::error_code ec;
    const fs::path library = fs::canonical(fs::path(info.dli_fname), ec);
    if (ec)
        return {};
    return library.parent_path().parent_path().string(); // <prefix>/lib/libdfx.so
}

} // namespace dfx
