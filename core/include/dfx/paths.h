// SPDX-License-Identifier: Apache-2.0
// Where DropletFX is installed: the folder above the one holding libdfx (the
// build tree's build/, or the install prefix), found from the library itself so
// every host — dfxtool, the Python module inside python3 — finds the same
// plugins (<prefix>/lib/dfx/plugins) and bundled OCIO config
// (<prefix>/share/dfx/ocio_configs).
#pragma once

#include <string>

namespace dfx {

/// The prefix libdfx was loaded from ("" when it cannot be told).
std::string install_prefix();

} // namespace dfx
