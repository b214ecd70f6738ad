// SPDX-License-Identifier: Apache-2.0
// dfxtool entry point; everything else is in dfxtool.cpp. Only main exits.
#include "dfxtool.h"

int
main(int argc, char* argv[])
{
    return dfx::tool::run(std::vector<std::string>(argv + 1, argv + argc));
}
