// SPDX-License-Identifier: Apache-2.0
// Robust statistics shared by the measuring operators (DofEstimate, Grain).
#pragma once

#include <algorithm>
#include <vector>

namespace dfx {

/// The median of `v` (the mean of the two middle values for an even count);
/// 0 for an empty list. Takes a copy: the order of the caller's list stays.
inline double
median(std::vector<double> v)
{
    if (v.empty())
        return 0.0;
    const size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + long(mid), v.end());
    double m = v[mid];
    if (v.size() % 2 == 0)
        m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + long(mid)));
    return m;
}

} // namespace dfx
