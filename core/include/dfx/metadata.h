// SPDX-License-Identifier: Apache-2.0
// Small results travel as `dfx:` metadata on images (docs/design.md §1): E_sun,
// L_env, the sun direction, μ, SH coefficients, camera. They survive EXR round
// trips and the next operator in a chain reads them; an explicit parameter
// overrides metadata.
#pragma once

#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>

namespace dfx {

/// Store `values` as a float array attribute `name` (e.g. "dfx:Esun").
void set_float_array(
    OIIO::ImageSpec& spec, const std::string& name, const std::vector<float>& values);
/// Read a float array attribute of `count` values (any count when 0). Accepts
/// float arrays, single floats and strings of numbers ("1 0.5 0.2" or "1,0.5,0.2").
bool get_float_array(const OIIO::ImageSpec& spec, const std::string& name,
    std::vector<float>& values, size_t count = 0);
/// Copy every `dfx:*` attribute of `src` onto `dst` (metadata flowing along a chain).
void copy_dfx_metadata(OIIO::ImageSpec& dst, const OIIO::ImageSpec& src);

} // namespace dfx
