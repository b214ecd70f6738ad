// SPDX-License-Identifier: Apache-2.0
// Fuzz input as a file: the targets that feed the host's read path write the
// bytes after the first to a per-process file whose extension the first byte
// picks, and remove it when the input is done.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace dfx_fuzz {

class InputFile {
public:
    /// `exts`: the extensions (with the dot) the first byte chooses among.
    template <size_t N>
    InputFile(const char* stem, const char* const (&exts)[N], const uint8_t* data, size_t size)
    {
        if (size < 1)
            return;
        path_ = std::string("/tmp/") + stem + "_" + std::to_string(getpid()) + exts[data[0] % N];
        FILE* f = std::fopen(path_.c_str(), "wb");
        if (!f) {
            path_.clear();
            return;
        }
        ok_ = std::fwrite(data + 1, 1, size - 1, f) == size - 1;
        ok_ = std::fclose(f) == 0 && ok_;
    }
    ~InputFile()
    {
        if (!path_.empty())
            std::remove(path_.c_str());
    }
    InputFile(const InputFile&) = delete;
    InputFile& operator=(const InputFile&) = delete;
    bool ok() const { return ok_; }
    const std::string& path() const { return path_; }

private:
    std::string path_;
    bool ok_ = false;
};

} // namespace dfx_fuzz
