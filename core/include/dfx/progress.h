// SPDX-License-Identifier: Apache-2.0
// A progress bar on stderr, drawn only when stderr is a terminal (or when
// forced with -v, as plain percentage lines). Thread-safe updates, redrawn at
// most every 100 ms.
#pragma once

#include <atomic>
#include <chrono>
#include <mutex>
#include <string>

#include <dfx/operator.h>

namespace dfx {

class ProgressBar {
public:
    enum class Mode { Off, Bar, Lines };
    ProgressBar(std::string label, Mode mode);
    ~ProgressBar();
    void update(double fraction);
    void finish();
    ProgressFn callback();
    /// Bar when stderr is a terminal, Lines when verbose, else Off.
    static Mode mode_for(bool verbose, bool quiet);

private:
    std::string m_label;
    Mode m_mode;
    std::mutex m_mutex;
    int m_last_percent = -1;
    bool m_finished = false;
    std::chrono::steady_clock::time_point m_last_draw;
};

} // namespace dfx
