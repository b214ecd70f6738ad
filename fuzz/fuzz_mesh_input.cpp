// SPDX-License-Identifier: Apache-2.0
// Mesh file bytes -> the host's read path: the mesh file checks (size, PLY
// header against the body and the budget), Open Asset Import, the scene graph
// walk, welding and check_mesh. The first byte picks the extension the bytes
// are read as.
#include <cstddef>
#include <cstdint>
#include <string>

#include <dfx/budget.h>
#include <dfx/mesh.h>

#include "fuzz_file.h"

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    static const bool budget_set = [] {
        dfx::set_memory_budget(std::uint64_t(64) << 20, "fuzzing");
        return true;
    }();
    (void)budget_set;
    static const char* const exts[] = { ".obj", ".ply", ".gltf", ".glb" };
    const dfx_fuzz::InputFile file("dfx_fuzz_mesh", exts, data, size);
    if (!file.ok())
        return 0;
    dfx::MeshList meshes;
    std::string why;
    (void)dfx::read_meshes(file.path(), meshes, &why, dfx::MeshFrame::YUp);
    return 0;
}
