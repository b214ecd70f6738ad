// SPDX-License-Identifier: Apache-2.0
// Progress: a bar only on a terminal; lines with -v otherwise; nothing when quiet.
#include <gtest/gtest.h>

#include <unistd.h>

#include <dfx/progress.h>

using dfx::ProgressBar;

TEST(Progress, ModeFollowsTerminalVerboseAndQuiet)
{
    const bool tty = isatty(STDERR_FILENO);
    EXPECT_EQ(ProgressBar::mode_for(false, true), ProgressBar::Mode::Off) << "quiet wins";
    EXPECT_EQ(ProgressBar::mode_for(true, true), ProgressBar::Mode::Off);
    if (tty) {
        EXPECT_EQ(ProgressBar::mode_for(false, false), ProgressBar::Mode::Bar);
    } else {
        // ctest runs us without a terminal: silent unless verbose.
        EXPECT_EQ(ProgressBar::mode_for(false, false), ProgressBar::Mode::Off);
        EXPECT_EQ(ProgressBar::mode_for(true, false), ProgressBar::Mode::Lines);
    }
}

TEST(Progress, LinesModePrintsTenPercentSteps)
{
    testing::internal::CaptureStderr();
    {
        ProgressBar bar("work", ProgressBar::Mode::Lines);
        auto cb = bar.callback();
        for (int i = 0; i <= 1000; ++i)
            cb(i / 1000.0);
    }
    const std::string out = testing::internal::GetCapturedStderr();
    EXPECT_NE(out.find("work: 0%"), std::string::npos) << out;
    EXPECT_NE(out.find("work: 50%"), std::string::npos) << out;
    EXPECT_NE(out.find("work: 100%"), std::string::npos) << out;
    size_t lines = 0;
    for (char c : out)
        lines += c == '\n';
    EXPECT_EQ(lines, 11u) << out;
}

TEST(Progress, OffModePrintsNothing)
{
    testing::internal::CaptureStderr();
    {
        ProgressBar bar("work", ProgressBar::Mode::Off);
        for (int i = 0; i <= 10; ++i)
            bar.update(i / 10.0);
    }
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}
