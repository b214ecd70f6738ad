// SPDX-License-Identifier: Apache-2.0
// A Google Benchmark reporter that remembers the median real time of each
// benchmark, so a benchmark program can print ratios against its reference
// measured in the same run.
#pragma once

#include <cstdio>
#include <map>
#include <string>

#include <benchmark/benchmark.h>

namespace dfx_bench {

class MedianReporter : public benchmark::ConsoleReporter {
public:
    void ReportRuns(const std::vector<Run>& runs) override
    {
        for (const Run& run : runs)
            if (run.run_type == Run::RT_Aggregate && run.aggregate_name == "median")
                m_median_seconds[run.run_name.function_name]
                    = run.GetAdjustedRealTime() / benchmark::GetTimeUnitMultiplier(run.time_unit);
        ConsoleReporter::ReportRuns(runs);
    }
    /// Median seconds per iteration, or 0 if unknown.
    double seconds(const std::string& name) const
    {
        auto it = m_median_seconds.find(name);
        return it == m_median_seconds.end() ? 0.0 : it->second;
    }

private:
    std::map<std::string, double> m_median_seconds;
};

/// Run everything with `repetitions` and median aggregates; returns the reporter.
inline void
run_with_medians(int argc, char** argv, MedianReporter& reporter)
{
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks(&reporter);
    benchmark::Shutdown();
}

} // namespace dfx_bench
