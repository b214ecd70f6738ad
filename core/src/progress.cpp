// SPDX-License-Identifier: Apache-2.0
#include <dfx/progress.h>

#include <unistd.h>

#include <cstdio>

namespace dfx {

ProgressBar::ProgressBar(std::string label, Mode mode)
    : m_label(std::move(label))
    , m_mode(mode)
{
}

ProgressBar::~ProgressBar()
{
    finish();
}

ProgressBar::Mode
ProgressBar::mode_for(bool verbose, bool quiet)
{
    if (quiet)
        return Mode::Off;
    if (isatty(STDERR_FILENO))
        return Mode::Bar;
    return verbose ? Mode::Lines : Mode::Off;
}

void
ProgressBar::update(double fraction)
{
    if (m_mode == Mode::Off)
        return;
    std::lock_guard<std::mutex> lock(m_mutex);
    if (m_finished)
        return;
    fraction = fraction < 0 ? 0 : (fraction > 1 ? 1 : fraction);
    const int percent = int(fraction * 100.0);
    const auto now = std::chrono::steady_clock::now();
    if (m_mode == Mode::Bar) {
        if (percent == m_last_percent
            || (now - m_last_draw < std::chrono::milliseconds(100) && percent < 100))
            return;
        const int width = 40, filled = int(fraction * width);
        std::fprintf(stderr, "\r%-16s [%.*s%*s] %3d%%", m_label.c_str(), filled,
            "========================================", width - filled, "", percent);
        std::fflush(stderr);
    } else {
        if (m_last_percent >= 0 && percent / 10 == m_last_percent / 10)
            return;
        std::fprintf(stderr, "%s: %d%%\n", m_label.c_str(), (percent / 10) * 10);
    }
    m_last_percent = percent;
    m_last_draw = now;
}

void
ProgressBar::finish()
{
    std::lock_guard<std::mutex> lock(m_mutex);
    if (m_finished)
        return;
    m_finished = true;
    if (m_mode == Mode::Bar && m_last_percent >= 0) {
        std::fprintf(stderr, "\r%*s\r", 16 + 40 + 8, "");
        std::fflush(stderr);
    }
}

ProgressFn
ProgressBar::callback()
{
    return [this](double f) { update(f); };
}

} // namespace dfx
