// SPDX-License-Identifier: Apache-2.0
// The differential composite of one value (paper §6, after Debevec 1998), the
// one expression DifferentialComposite computes and DropletRender's passes
// rebuild (plugins/dropletrender/README.md "Passes"):
//
//   I_f = M·I_aug + (1 − M)·(I_aug + I − I_naug)
//
// computed as I + ((I_aug − I_naug) + M·(I_naug − I)): branch-free, and exactly
// I where M = 0 and I_aug = I_naug (both terms are 0).
#pragma once

namespace dfx {

/// One channel of one pixel: photo `I`, renders `aug` / `naug`, coverage `M`.
inline float
differential_composite_value(float I, float aug, float naug, float M)
{
    return I + ((aug - naug) + M * (naug - I));
}

} // namespace dfx
