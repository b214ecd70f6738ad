// SPDX-License-Identifier: Apache-2.0
// Threading helper shared by the operators: run a TBB-parallel body with at
// most `nthreads` threads (0 = TBB's default, i.e. all cores or the host's
// --threads limit). Results must not depend on the thread count; this only
// bounds concurrency.
#pragma once

#include <tbb/task_arena.h>

namespace dfx {

template <class Fn>
void
run_with_threads(int nthreads, Fn&& fn)
{
    if (nthreads > 0) {
        tbb::task_arena arena(nthreads);
        arena.execute(fn);
    } else {
        fn();
    }
}

} // namespace dfx
